"""Files the command line reads and writes: checked before any computation, never clobbered.

Inputs (`check_input_file`) must be regular files that can be opened: a folder, a FIFO (which
would block the reader forever), a device or an over-long name is refused with one line.

Outputs are checked before the run (`check_output_file`, `check_output_dir`): the folder a file
or a new output folder goes into must exist (it is never created) and accept a new file (probed by creating one: ``os.access`` says yes to root on a
read-only mount), and an existing output is refused unless ``--force`` is given. A folder of
outputs is only ever reused for the same command's outputs: a folder holding other files is
refused even with ``--force``, so new files are never mixed into unrelated old ones.

Files are written through a temporary created exclusively beside the target
(`create_exclusive`: ``O_CREAT | O_EXCL | O_NOFOLLOW``, a name no other run uses), so neither a
planted symlink nor an earlier killed run's temporary file is ever opened or truncated; `publish`
moves the finished file into place (refusing to replace one that appeared meanwhile unless
asked to), and `keep_as` keeps an interrupted one under a name that says so.
"""

from __future__ import annotations

import errno
import os
import stat
import tomllib
from pathlib import Path
from typing import Any, Iterable

from .errors import OutputError, ParameterError

_EXCLUSIVE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


def _quoted(path: str | os.PathLike) -> str:
    return repr(os.fspath(path))


def check_input_file(path: str | os.PathLike, what: str) -> Path:
    """``path`` if it names a readable regular file; ParameterError (missing, folder, FIFO,
    device, over-long name) or OutputError (exists but cannot be read) naming ``what``."""
    where = f"{what} {_quoted(path)}"
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ParameterError(f"{where} does not exist") from None
    except OSError as exc:  # ENAMETOOLONG, ENOTDIR, ELOOP, EACCES on a parent
        raise ParameterError(f"{where}: {exc.strerror}") from None
    except ValueError:  # an embedded NUL byte
        raise ParameterError(f"{where}: not a valid file name") from None
    if stat.S_ISDIR(info.st_mode):
        raise ParameterError(f"{where} is a folder, not a file")
    if not stat.S_ISREG(info.st_mode):
        raise ParameterError(f"{where} is not a regular file (a FIFO, socket or device is not read)")
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise OutputError(f"{where} cannot be read: {exc.strerror}") from None
    return Path(path)


def read_toml(path: str | Path, what: str = "parameter file") -> dict[str, Any]:
    """The table of a TOML file; ParameterError naming ``what`` and the file if it cannot be read."""
    where = f"{what} {str(path)!r}"
    check_input_file(path, what)  # a FIFO would block the read forever; a folder is no file
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ParameterError(f"{where} does not exist") from None
    except IsADirectoryError:
        raise ParameterError(f"{where} is a folder") from None
    except OSError as exc:
        raise ParameterError(f"{where} cannot be read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{where} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(f"{where} is nested too deeply to be a {what}") from None


def _probe(folder: Path, option: str, path: str | os.PathLike) -> None:
    """Create and remove a file in ``folder``: OutputError if the folder does not take one."""
    probe = folder / f".regen-mj-write-test-{os.getpid()}"
    try:
        fd = os.open(probe, _EXCLUSIVE, 0o600)
    except FileExistsError:
        return  # another check of this process left it: the folder takes files
    except OSError as exc:
        raise OutputError(f"{option} {_quoted(path)}: cannot write in {str(folder)!r} "
                          f"({exc.strerror})") from None
    os.close(fd)
    probe.unlink(missing_ok=True)


def _missing_folder(option: str, path: str | os.PathLike, parent: Path) -> str:
    return (f"{option} {_quoted(path)}: folder {str(parent)!r} does not exist (output folders are "
            "never created: make it first); not written")


def check_output_file(path: str | os.PathLike, option: str, suffixes: Iterable[str] | None = None,
                      *, force: bool = False) -> Path:
    """Check an output file before any computation.

    ParameterError: a suffix not in ``suffixes``. OutputError (exit 4): the folder does not exist
    or does not take new files, the file exists (without ``force``), or something that is not a
    regular file is in its place (a folder, a FIFO, a device: never written to).
    """
    if not str(path).strip():
        raise ParameterError(f"{option} {_quoted(path)}: an empty path is no file name")
    out = Path(path)
    suffixes = tuple(suffixes or ())
    if suffixes and out.suffix.lower() not in suffixes:
        raise ParameterError(f"{option} {_quoted(path)}: accepted file types are {', '.join(suffixes)}")
    try:
        parent = out.resolve().parent if out.name else out.resolve()
        if not parent.exists():
            raise OutputError(_missing_folder(option, path, parent))
        if not parent.is_dir():
            raise OutputError(f"{option} {_quoted(path)}: {str(parent)!r} is not a folder; not written")
        if out.is_dir():
            raise OutputError(f"{option} {_quoted(path)}: is a folder, not a file; not written")
        exists = os.path.lexists(out)
        if exists and not (out.is_symlink() or out.is_file()):
            raise OutputError(f"{option} {_quoted(path)}: exists and is not a regular file; not written")
    except OSError as exc:  # an over-long name, a loop of links
        raise ParameterError(f"{option} {_quoted(path)}: {exc.strerror}") from None
    if exists and not force:
        raise OutputError(f"{option} {_quoted(path)} exists; pass --force to overwrite it")
    _probe(parent, option, path)
    return out


def check_output_dir(path: str | os.PathLike, option: str, *, command: str,
                     marker: str | tuple[str, ...], force: bool = False) -> Path:
    """Check an output folder before any computation.

    A new or empty folder is accepted. A non-empty one is accepted only with ``force`` and only if
    it holds ``marker`` (a file ``command`` always writes, or one of several: so it is an earlier
    output of the same command); a folder of other files is refused even with ``force``. The folder,
    or for a new one its parent, must exist and take new files (OutputError otherwise: a missing
    parent is never created, ``--out /no/such/dir/results`` is refused before any work). A file
    in the folder's place, or in its parent's, is an OutputError too (exit 4, as for any output
    that cannot be written; never replaced, even with ``force``).
    """
    out = Path(path)
    try:
        if out.exists() and not out.is_dir():
            raise OutputError(f"{option} {_quoted(path)}: exists and is not a folder; not written")
        if out.is_dir():
            entries = sorted(p.name for p in out.iterdir())
            markers = (marker,) if isinstance(marker, str) else marker
            if entries and not set(markers) & set(entries):
                shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
                raise OutputError(
                    f"{option} {_quoted(path)} holds files that {command} did not write ({shown}); "
                    "name a new or empty folder")
            if entries and not force:
                raise OutputError(f"{option} {_quoted(path)} holds an earlier {command} output; "
                                  "pass --force to overwrite it")
            _probe(out, option, path)
            return out
        parent = out.resolve().parent
        exists = parent.exists()
    except OSError as exc:
        raise ParameterError(f"{option} {_quoted(path)}: {exc.strerror}") from None
    if not exists:
        raise OutputError(_missing_folder(option, path, parent))
    if not parent.is_dir():
        raise OutputError(f"{option} {_quoted(path)}: {str(parent)!r} is not a folder; not written")
    _probe(parent, option, path)
    return out


def create_exclusive(path: str | os.PathLike, tag: str = "partial") -> tuple[int, Path]:
    """(fd, name) of a new file ``PATH.<pid>.<tag>`` (or ``PATH.<pid>-<k>.<tag>``) created with
    O_EXCL | O_NOFOLLOW: never an existing file or a symlink's target. Mode 0666 less the umask."""
    path = Path(path)
    for k in range(1000):
        name = path.with_name(f"{path.name}.{os.getpid()}{'' if k == 0 else f'-{k}'}.{tag}")
        try:
            return os.open(name, _EXCLUSIVE, 0o666), name
        except FileExistsError:
            continue
    raise OutputError(f"cannot create a temporary file beside {str(path)!r}: 1000 names are taken")


def publish(tmp: Path, path: str | os.PathLike, *, overwrite: bool) -> Path:
    """Move the finished ``tmp`` to ``path``; without ``overwrite``, refuse (OutputError, ``tmp``
    kept) if ``path`` appeared meanwhile."""
    path = Path(path)
    if overwrite:
        os.replace(tmp, path)
        return path
    try:
        os.link(tmp, path)  # atomic "create if absent"
    except FileExistsError:
        raise OutputError(f"{str(path)!r} appeared while the run went; the output is kept in "
                          f"{str(tmp)!r} (pass --force to overwrite)") from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        if os.path.lexists(path):  # no hard links here: check, then rename
            raise OutputError(f"{str(path)!r} appeared while the run went; the output is kept in "
                              f"{str(tmp)!r} (pass --force to overwrite)") from None
        os.replace(tmp, path)
        return path
    os.unlink(tmp)
    return path


def keep_as(tmp: Path, path: str | os.PathLike, tag: str = "interrupted") -> Path:
    """Rename ``tmp`` to ``STEM.<tag>SUFFIX`` beside ``path`` (``STEM.<tag>-2SUFFIX``, ... if
    taken; never replacing a file); returns the name it now has."""
    path = Path(path)
    for k in range(1, 1000):
        name = path.with_name(f"{path.stem}.{tag}{'' if k == 1 else f'-{k}'}{path.suffix}")
        try:
            return publish(tmp, name, overwrite=False)
        except OutputError:
            continue
    return tmp


def write_atomic(path: str | os.PathLike, data: bytes, *, overwrite: bool = True) -> Path:
    """Write ``data`` to an exclusive temporary beside ``path``, then `publish` it."""
    fd, tmp = create_exclusive(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        return publish(tmp, path, overwrite=overwrite)
    except OutputError:
        raise  # the temporary holds the output: publish says where
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
