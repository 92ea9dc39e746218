"""What a user can rely on at the edges (issue 15; README "Guarantees"): no data lost or clobbered,
children that die with the parent, and one line for input the machine cannot or should not run.

CLI cases run the installed console script in a subprocess in a temporary folder, because exit
statuses, stderr, signals and stray processes are properties of the real command; signals are
real SIGINT / SIGTERM / SIGKILL sent to that child.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from conftest import default_sigint
from regen_mj.errors import OutputError, ParameterError


def _script() -> list[str]:
    exe = Path(sys.executable).with_name("regen-mj")
    return [str(exe)] if exe.is_file() else [sys.executable, "-P", "-m", "regen_mj.cli"]


ENV = dict(os.environ, MPLBACKEND="Agg")
ENV.pop("PYTHONPATH", None)


def cli(*args: str, cwd: Path, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([*_script(), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=ENV, **kwargs)


def start(*args: str, cwd: Path, **kwargs) -> subprocess.Popen:
    kwargs.setdefault("stdout", subprocess.PIPE)
    kwargs.setdefault("stderr", subprocess.PIPE)
    kwargs.setdefault("preexec_fn", default_sigint)  # Ctrl-C reaches it under a parent ignoring SIGINT
    return subprocess.Popen([*_script(), *args], cwd=cwd, env=ENV, **kwargs)


def one_line(proc, status: int, *fragments: str) -> str:
    """Asserts the one-line error contract; returns the line."""
    err = proc.stderr if isinstance(proc.stderr, str) else proc.stderr.decode()
    assert "Traceback" not in err, err
    assert proc.returncode == status, (proc.returncode, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("regen-mj"), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def wait_for(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def children(pid: int) -> list[int]:
    """Pids whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry.name))
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


LONG_RUN = ["run", "--controller", "constant-current", "--current", "0.5", "--duration", "600",
            "--warmup", "1"]


# -- logs: never lost, never clobbered ---------------------------------------------------------
def _partials(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.partial"))


def _started_log(proc: subprocess.Popen, folder: Path, size: int = 1 << 20) -> Path:
    """Waits until the run's temporary log holds at least one complete chunk (``size`` bytes)."""
    def ready():
        assert proc.poll() is None, proc.stderr.read().decode()
        found = [p for p in _partials(folder) if p.stat().st_size > size]
        return found[0] if found else None

    return wait_for(ready, 120, "the first chunks of the log")


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_interrupted_run_keeps_its_log(tmp_path, sig, status):
    """Catches Ctrl-C / SIGTERM deleting the whole log of a long run (37 MB lost in issue 15), or
    keeping it under the finished name as if the run had completed."""
    from regen_mj.mcaplog import read_log, scan_log

    proc = start(*LONG_RUN, "--mcap", "run.mcap", cwd=tmp_path)
    _started_log(proc, tmp_path)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    proc.stderr = err
    line = one_line(proc, status, "run.interrupted.mcap")
    assert ("terminated" if sig == signal.SIGTERM else "interrupted") in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.interrupted.mcap"]
    log = read_log(tmp_path / "run.interrupted.mcap")
    assert len(log.time) > 1000 and log.complete
    np.testing.assert_array_equal(log.time, np.arange(len(log.time)) * 5e-4)  # every step, none lost
    summary = scan_log(tmp_path / "run.interrupted.mcap")
    assert summary.interrupted and summary.steps == len(log.time)
    info = json.loads(cli("log", "run.interrupted.mcap", "--json", cwd=tmp_path).stdout)
    assert info["interrupted"] and info["steps"] == len(log.time)


def test_killed_run_is_readable_and_a_second_run_does_not_truncate_it(tmp_path):
    """Catches SIGKILL leaving nothing readable, and a second run of the same command truncating
    the first run's temporary file (issue 15: both runs used FILE.partial)."""
    from regen_mj.mcaplog import read_log

    proc = start(*LONG_RUN, "--mcap", "run.mcap", cwd=tmp_path)
    first = _started_log(proc, tmp_path)
    proc.kill()
    proc.communicate(timeout=30)
    kept = first.read_bytes()
    log = read_log(first)
    assert not log.complete and len(log.time) > 1000
    again = cli("run", "--duration", "1", "--warmup", "0.2", "--mcap", "run.mcap", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert first.read_bytes() == kept
    assert read_log(tmp_path / "run.mcap").complete


def test_planted_symlink_is_never_followed(tmp_path):
    """Catches the temporary log being opened through an existing path: a symlink planted at
    FILE.partial (the old name) or at the exact name this process would use had its target
    overwritten."""
    from regen_mj import RunConfig, run
    from regen_mj.controllers import ConstantCurrent
    from regen_mj.mcaplog import McapRecorder, read_log

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    for name in ("run.mcap.partial", f"run.mcap.{os.getpid()}.partial"):
        (tmp_path / name).symlink_to(victim)
    rec = McapRecorder(tmp_path / "run.mcap")
    rec.finish(run(ConstantCurrent(0.5), RunConfig(duration=0.3, warmup=0.0), record=False, sink=rec))
    assert victim.read_text() == "precious\n"
    assert read_log(tmp_path / "run.mcap").complete
    # The same through the command line (its own pid is unknown here: the old fixed name).
    (tmp_path / "cli.mcap.partial").symlink_to(victim)
    proc = cli("run", "--duration", "0.5", "--warmup", "0.1", "--mcap", "cli.mcap", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert victim.read_text() == "precious\n"


def test_log_of_a_file_cut_inside_its_first_chunk_is_one_line(tmp_path):
    """Catches `regen-mj log` crashing (a reshape of zero messages, issue 15) on a log cut before
    its first complete chunk, at every cut point, and a cut file being called corrupt."""
    from regen_mj.mcaplog import read_log, scan_log

    proc = cli("run", "--duration", "2", "--warmup", "0.2", "--mcap", "run.mcap", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = (tmp_path / "run.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    for size in [*range(0, 400, 7), *range(400, len(data), max(len(data) // 150, 1))]:
        cut.write_bytes(data[:size])
        for reader in (read_log, scan_log):
            try:
                log = reader(cut)
            except ParameterError as exc:
                assert "corrupt" not in str(exc), (size, exc)
                continue
            steps = len(log.time) if hasattr(log, "time") else log.steps
            assert steps > 0
    cut.write_bytes(data[:len(data) // 20])  # inside the first chunk (1 MiB chunks: one chunk here)
    one_line(cli("log", "cut.mcap", cwd=tmp_path), 2, "cut.mcap", "first chunk")


def test_log_memory_does_not_grow_with_the_file(tmp_path):
    """Catches `regen-mj log` holding every message in memory (1.1 GB for a 142 MB log, issue 15):
    the peak RSS for a log 10 times longer stays within 15 MB of the short one's (holding the
    messages, as the former reader did, adds about 30 MB here: measured 40 -> 69 MB from 5 to 20 s)."""
    for name, duration in (("short.mcap", "2"), ("long.mcap", "20")):
        proc = cli("run", "--duration", duration, "--warmup", "0.2", "--mcap", name, cwd=tmp_path,
                   timeout=300)
        assert proc.returncode == 0, proc.stderr

    def peak_rss(name: str) -> int:
        proc = start("log", name, cwd=tmp_path, stdout=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        assert proc.returncode == 0
        proc.stderr.close()
        return usage.ru_maxrss * 1024

    short, long = peak_rss("short.mcap"), peak_rss("long.mcap")
    assert (tmp_path / "long.mcap").stat().st_size > 8 * (tmp_path / "short.mcap").stat().st_size
    assert long - short < 15e6, (short, long)


# -- outputs: checked first, never overwritten silently -----------------------------------------
@pytest.fixture()
def folder(tmp_path):
    (tmp_path / "old.mcap").write_bytes(b"old log")
    (tmp_path / "old.html").write_text("old page")
    (tmp_path / "old.png").write_bytes(b"old image")
    (tmp_path / "old.toml").write_text("old = 1\n")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "thesis.tex").write_text("mine")
    return tmp_path


RUN = ["run", "--duration", "1", "--warmup", "0.2"]
EXISTING = {
    "mcap": [*RUN, "--mcap", "old.mcap"],
    "html": [*RUN, "--html", "old.html"],
    "plot": ["rig", "--frequency", "8.3", "--amplitude", "0.01", "--current", "1", "--plot", "old.png"],
    "generator-out": ["generator", "fem", "--out", "old.toml"],
    "generator-plot": ["generator", "fem", "--plot", "old.png"],
}


@pytest.mark.parametrize("case", list(EXISTING))
def test_existing_output_is_refused_without_force(folder, case):
    """Catches a silent overwrite of an existing output (issue 15: 7 cases), and a refusal that
    comes after the computation (the generator's FEM takes minutes: this must be immediate)."""
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    t0 = time.monotonic()
    proc = cli(*EXISTING[case], cwd=folder)
    one_line(proc, OutputError.exit_status, EXISTING[case][-1], "--force")
    assert time.monotonic() - t0 < 30
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == before


def test_force_overwrites(folder):
    """Catches --force being ignored or leaving the old file in place."""
    proc = cli(*RUN, "--mcap", "old.mcap", "--html", "old.html", "--force", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert (folder / "old.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert (folder / "old.html").read_text().startswith("<!DOCTYPE html>")
    assert not list(folder.glob("*.partial"))


def test_output_folders_are_checked_before_the_study(folder):
    """Catches tune/reproduce writing into a folder of unrelated files (even with --force), into
    an earlier output without --force, and a read-only folder failing only after the whole
    optimisation (the tune below would take minutes)."""
    tune = ["tune", "passive", "--pop", "8", "--gens", "200", "--duration", "8", "--warmup", "1"]
    one_line(cli(*tune, "--out", "foreign", "--force", cwd=folder), 4, "foreign", "did not write")
    one_line(cli("reproduce", "--quick", "--out", "foreign", cwd=folder), 4, "foreign", "did not write")
    earlier = folder / "earlier"
    earlier.mkdir()
    (earlier / "tune.json").write_text("{}")
    one_line(cli(*tune, "--out", "earlier", cwd=folder), 4, "earlier", "--force")
    readonly = "/sys/regen-mj-test-out"  # sysfs takes no new files, even from root
    t0 = time.monotonic()
    one_line(cli(*tune, "--out", readonly, cwd=folder), 4, readonly, "cannot write")
    assert time.monotonic() - t0 < 30
    assert sorted(p.name for p in (folder / "foreign").iterdir()) == ["thesis.tex"]


def test_reproduce_checks_the_reference_before_the_study(tmp_path):
    """Catches `reproduce --reference` with a valid but empty file running the whole study and
    dying before the report (issue 15): it must fail at once, before the output folder exists."""
    (tmp_path / "empty.toml").write_text("")
    t0 = time.monotonic()
    one_line(cli("reproduce", "--quick", "--out", "res", "--reference", "empty.toml", cwd=tmp_path),
             2, "empty.toml")
    assert time.monotonic() - t0 < 30
    assert not (tmp_path / "res").exists()


def test_broken_pipe_and_full_disk_are_one_line(tmp_path):
    """Catches a traceback (or a second 'Exception ignored' line at exit) when stdout is a closed
    pipe (`regen-mj run --json | head -0`) or a full disk (/dev/full)."""
    proc = start(*RUN, "--json", cwd=tmp_path, stdin=subprocess.DEVNULL)
    proc.stdout.close()  # head -0: the reader is gone before the output comes
    _, err = proc.communicate(timeout=120)
    proc.stderr = err
    one_line(proc, 4, "broken pipe")
    with open("/dev/full", "w") as full:
        proc = subprocess.run([*_script(), *RUN, "--json"], cwd=tmp_path, stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=120, env=ENV)
    one_line(proc, 4, "No space left on device")


@pytest.mark.parametrize("delay", [0.5, 1.0, 2.0])
def test_ctrl_c_during_start_up_is_one_line(tmp_path, delay):
    """Catches a KeyboardInterrupt traceback while the command starts (imports of MuJoCo and
    numpy, parsing, building the road). The first ~50 ms, in which the interpreter and pip's
    wrapper script import `re` before any regen-mj code runs, are Python's own (README)."""
    proc = start(*LONG_RUN, cwd=tmp_path)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    text = err.decode()
    assert "Traceback" not in text, text
    assert proc.returncode in (130, -signal.SIGINT), (proc.returncode, text)
    assert len(text.strip().splitlines()) <= 1, text


# -- processes: children die with the parent ----------------------------------------------------
def _view(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, int]:
    proc = start("view", "--duration", "0.6", "--warmup", "0.1", *extra, cwd=tmp_path)
    line = proc.stdout.readline().decode()
    while line and "meshcat replay:" not in line:
        line = proc.stdout.readline().decode()
    match = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
    assert match, (line, proc.stderr.read().decode() if proc.poll() is not None else "")
    return proc, int(match.group(1))


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_view_server_dies_with_the_viewer(tmp_path, sig):
    """Catches the meshcat server left listening on its port after `view` is terminated or
    killed (issue 15), and a SIGTERM that ends `view` with a traceback."""
    proc, port = _view(tmp_path)
    servers = children(proc.pid)
    assert servers and _listening(port)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    if sig == signal.SIGTERM:
        proc.stderr = err
        one_line(proc, 143, "terminated")
    wait_for(lambda: not any(alive(pid) for pid in servers), 15, "the server to exit")
    wait_for(lambda: not _listening(port), 15, "the port to close")


def test_view_server_imports_only_the_installed_package(tmp_path):
    """Catches the server being started so that a `regen_mj/viz/server.py` in the user's folder
    runs (issue 15: `python -m` imports from the current folder first)."""
    planted = tmp_path / "regen_mj" / "viz"
    planted.mkdir(parents=True)
    (tmp_path / "regen_mj" / "__init__.py").write_text("")
    (planted / "__init__.py").write_text("")
    marker = tmp_path / "PLANTED_CODE_RAN"
    (planted / "server.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n")
    proc, port = _view(tmp_path)
    try:
        assert _listening(port)
        assert not marker.exists()
    finally:
        proc.terminate()
        proc.communicate(timeout=30)


def test_crashed_view_server_is_a_service_error(tmp_path):
    """Catches a dead meshcat server reported as bad input (exit 2) instead of a helper-process
    failure (ServiceError, exit 5)."""
    proc, _ = _view(tmp_path)
    for pid in children(proc.pid):
        os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=30)
    proc.stderr = err
    one_line(proc, 5, "meshcat server exited")


def _workers(pid: int) -> list[int]:
    def cmdline(p: int) -> str:
        try:
            return Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")
        except OSError:
            return ""

    return [p for p in children(pid) if "multiprocessing" in cmdline(p) and "spawn_main" in cmdline(p)]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_tune_workers_die_with_tune(tmp_path, sig):
    """Catches `tune --workers 2` leaving its worker processes alive after SIGTERM (issue 15: three
    for a minute) or SIGKILL of the parent."""
    proc = start("tune", "passive", "--pop", "8", "--gens", "500", "--duration", "6", "--warmup", "1",
                 "--workers", "2", "--out", "t", cwd=tmp_path)
    workers = wait_for(lambda: (w := _workers(proc.pid)) and len(w) >= 2 and w, 120, "two workers")
    time.sleep(0.5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGTERM:
        proc.stderr = err
        one_line(proc, 143, "terminated")
    wait_for(lambda: not any(alive(p) for p in workers), 15, "the workers to exit")
    assert not (tmp_path / "t").exists() or not any((tmp_path / "t").iterdir())


# -- input the machine cannot or should not run -------------------------------------------------
LONG_NAME = "x" * 5000 + ".toml"
DEEP_TOML = "a = " + "[" * 50000 + "]" * 50000 + "\n"
DEEP_JSON = "[" * 50000 + "]" * 50000
SHORT = ["--duration", "2", "--warmup", "0.5"]
FEM = ["generator", "fem", "--positions", "5", "--mesh", "coarse"]
WEIGHTS_Q2_ZERO = 'controller = "lqr"\n[parameters]\nq1 = 3157000.0\nq2 = 0\nq3 = 1.118e11\n'
FILES = {
    "deep.toml": DEEP_TOML, "deep.json": DEEP_JSON, "empty.toml": "",
    "bump.toml": '[car]\nbump_stop = "false"\n', "mass.toml": "[car]\nsprung_mass = true\n",
    "elemrd.toml": "[elemrd]\nviscous_damping = 200.0\n", "q2.toml": WEIGHTS_Q2_ZERO,
}
# id: (argv, exit status, fragments the one line must hold)
BAD = {
    "dt-subnormal": (["run", *SHORT, "--dt", "1e-320"], 2, ["1e-320", "subnormal"]),
    "speed-subnormal": (["run", *SHORT, "--speed", "1e-320"], 2, ["1e-320", "subnormal"]),
    "warmup-subnormal": (["run", "--duration", "2", "--warmup", "1e-320"], 2, ["subnormal"]),
    "duration-huge": (["run", "--duration", "1e23", "--warmup", "1"], 2, ["1e+23", "accepted is at most"]),
    "dt-tiny": (["run", "--duration", "60", "--warmup", "1", "--dt", "1e-9"], 2, ["1e-09", "accepted is at most"]),
    "view-duration-huge": (["view", "--duration", "1e23", "--warmup", "1"], 2, ["1e+23", "accepted is at most"]),
    "compare-duration-huge": (["compare", "--duration", "1e23", "--warmup", "1"], 2, ["accepted is at most"]),
    "full-car-duration-huge": (["run", "--model", "full_car", "--duration", "1e23", "--warmup", "1"], 2,
                               ["accepted is at most"]),
    "tune-gens-float": (["tune", "lqr", "--gens", "1e23"], 2, ["1e23", "integer"]),
    "tune-gens-huge": (["tune", "lqr", "--gens", str(10**23), "--out", "t"], 2, ["accepted is at most"]),
    "tune-pop-huge": (["tune", "lqr", "--pop", str(10**12), "--gens", "1", "--out", "t"], 2,
                      ["accepted is at most"]),
    "bench-repeats-huge": (["bench", "--repeats", str(10**23)], 2, ["accepted is at most"]),
    "bench-nsim-huge": (["bench", "--nsim", str(10**12)], 2, ["accepted is at most"]),
    "bench-repeats-float": (["bench", "--repeats", "1e23"], 2, ["1e23"]),
    "tune-workers-huge": (["tune", "lqr", "--workers", "100000", "--out", "t"], 2, ["100000", "accepted range"]),
    "bench-nthread-huge": (["bench", "--nthread", "100000"], 2, ["--nthread", "100000"]),
    # files that are not regular files, folders, over-long names, deep nesting
    "vehicle-fifo": (["run", *SHORT, "--vehicle", "fifo.toml"], 2, ["fifo.toml", "not a regular file"]),
    "weights-fifo": (["run", *SHORT, "--weights", "fifo.toml"], 2, ["fifo.toml", "not a regular file"]),
    "generator-fifo": (["run", *SHORT, "--controller", "constant-current", "--generator", "fifo.toml"], 2,
                       ["fifo.toml", "not a regular file"]),
    "log-fifo": (["log", "fifo.mcap"], 2, ["fifo.mcap", "not a regular file"]),
    "design-fifo": ([*FEM, "--design", "fifo.toml"], 2, ["fifo.toml", "not a regular file"]),
    "reference-fifo": (["reproduce", "--quick", "--out", "r", "--reference", "fifo.toml"], 2,
                       ["fifo.toml", "not a regular file"]),
    "log-folder": (["log", "dir"], 2, ["dir", "folder"]),
    "design-folder": ([*FEM, "--design", "dir"], 2, ["dir", "folder"]),
    "reference-folder": (["reproduce", "--quick", "--out", "r", "--reference", "dir"], 2, ["dir", "folder"]),
    "weights-folder": (["run", *SHORT, "--weights", "./dir"], 2, ["dir", "folder"]),
    "vehicle-long-name": (["run", *SHORT, "--vehicle", LONG_NAME], 2, ["File name too long"]),
    "log-long-name": (["log", LONG_NAME], 2, ["File name too long"]),
    "design-long-name": ([*FEM, "--design", LONG_NAME], 2, ["File name too long"]),
    "reference-long-name": (["reproduce", "--quick", "--out", "r", "--reference", LONG_NAME], 2,
                            ["File name too long"]),
    "vehicle-deep": (["run", *SHORT, "--vehicle", "deep.toml"], 2, ["deep.toml", "nested too deeply"]),
    "weights-deep": (["run", *SHORT, "--weights", "deep.toml"], 2, ["deep.toml", "nested too deeply"]),
    "reference-deep": (["reproduce", "--quick", "--out", "r", "--reference", "deep.toml"], 2,
                       ["deep.toml", "nested too deeply"]),
    "generator-deep-json": (["run", *SHORT, "--controller", "constant-current", "--generator", "deep.json"],
                            2, ["nested too deeply"]),
    # options that do not apply are refused, not ignored
    "passive-generator": (["run", *SHORT, "--generator", "x.toml"], 2, ["--generator", "ideal force"]),
    "passive-load": (["run", *SHORT, "--load", "open"], 2, ["--load", "ideal force"]),
    "passive-elemrd-file": (["run", *SHORT, "--vehicle", "elemrd.toml"], 2, ["elemrd.toml", "[elemrd]"]),
    "active-load": (["run", *SHORT, "--controller", "lqr", "--active", "--load", "open"], 2, ["--load"]),
    "passive-current": (["run", *SHORT, "--current", "1"], 2, ["--current", "constant-current"]),
    "skyhook-damping": (["run", *SHORT, "--controller", "skyhook", "--damping", "1000"], 2,
                        ["--damping", "passive"]),
    "controller-empty": (["run", *SHORT, "--controller", ""], 2, ["''", "available are"]),
    # typed parameter files; q2 > 0 as documented
    "bool-as-text": (["run", *SHORT, "--vehicle", "bump.toml"], 2, ["bump_stop", "true or false"]),
    "number-as-bool": (["run", *SHORT, "--vehicle", "mass.toml"], 2, ["sprung_mass", "a number"]),
    "q2-zero-option": (["run", *SHORT, "--controller", "lqr", "--q2", "0"], 2, ["0", "> 0"]),
    "q2-zero-file": (["run", *SHORT, "--weights", "q2.toml"], 2, ["q2"]),
    "reference-empty": (["reproduce", "--quick", "--out", "r", "--reference", "empty.toml"], 2,
                        ["empty.toml"]),
}


@pytest.fixture(scope="module")
def bad_results(tmp_path_factory):
    """Every BAD case through the console script, concurrently, each in its own folder."""
    folders = {case: tmp_path_factory.mktemp(case) for case in BAD}  # not in threads: mktemp races

    def one(case: str):
        folder = folders[case]
        for name, text in FILES.items():
            (folder / name).write_text(text)
        os.mkfifo(folder / "fifo.toml")
        os.mkfifo(folder / "fifo.mcap")
        (folder / "dir").mkdir()
        before = sorted(p.name for p in folder.iterdir())
        proc = cli(*BAD[case][0], cwd=folder, timeout=90)  # a hang raises TimeoutExpired
        return case, (proc, before, sorted(p.name for p in folder.iterdir()))

    with ThreadPoolExecutor(max_workers=max(2, 2 * (os.cpu_count() or 1))) as pool:
        return dict(pool.map(one, BAD))


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line(bad_results, case):
    """Catches a traceback, a hang (FIFO, gens 10**23), a numpy allocation of tens of GiB, an
    option silently ignored, a wrongly typed parameter accepted, or a file written before failing."""
    _, status, fragments = BAD[case]
    proc, before, after = bad_results[case]
    one_line(proc, status, *fragments)
    assert proc.stdout == ""
    assert after == before


def test_timestep_bound_in_the_message_is_accepted(tmp_path):
    """Catches the ELEMRD timestep message printing a bound (rounded to nearest) that is itself
    rejected ('<= 0.000535 s' while rejecting 0.000535)."""
    from regen_mj.limits import bound_text

    assert bound_text(0.00053499) == "0.000534" and float(bound_text(5.35e-4)) <= 5.35e-4
    for limit in np.geomspace(1e-6, 1e-2, 300):
        assert float(bound_text(limit)) <= limit
    elemrd = ["run", "--controller", "constant-current", "--current", "1", "--duration", "0.5",
              "--warmup", "0.1"]
    line = one_line(cli(*elemrd, "--dt", "0.001", cwd=tmp_path), 2, "accepted range for the ELEMRD")
    bound = re.search(r"dt <= ([0-9.e+-]+) s", line).group(1)
    proc = cli(*elemrd, "--dt", bound, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_json_never_holds_nan_tokens():
    """Catches `--json` printing a bare NaN (invalid JSON) or crashing on a NaN metric."""
    from regen_mj.cli.output import dumps

    text = dumps({"sma_rms": float("nan"), "load": float("inf"), "v": np.array([1.0, np.nan])})
    assert json.loads(text) == {"sma_rms": None, "load": "inf", "v": [1.0, None]}


# -- the Python API: the same errors as the CLI ---------------------------------------------------
@pytest.mark.parametrize("kwargs, fragment", [
    ({"seeds": []}, "at least one seed"),
    ({"seeds": [1.7]}, "1.7"),
    ({"seeds": [True]}, "True"),
    ({"seeds": ["a"]}, "'a'"),
    ({"seeds": [-1]}, "-1"),
    ({"seeds": [1, 2], "nthread": -1}, "nthread = -1"),
    ({"seeds": [1, 2], "nthread": 1.5}, "nthread = 1.5"),
    ({"nsim": 0}, "nsim = 0"),
    ({"seeds": [1, 2], "damping": np.array([1000.0, 1500.0, 2000.0])}, "(3,)"),
])
def test_api_bad_arguments_are_parameter_errors(kwargs, fragment):
    """Catches seeds=[1.7] running seed 1, nthread=-1 accepted, and TypeErrors / AttributeErrors
    where a ParameterError naming the argument belongs."""
    from regen_mj import RunConfig, run_batch
    from regen_mj.control import make_controller

    damping = kwargs.pop("damping", 1500.0)
    with pytest.raises(ParameterError, match=re.escape(fragment)):
        run_batch(make_controller("passive", damping=damping), RunConfig(duration=0.2, warmup=0.0), **kwargs)


def test_api_wrong_types_are_parameter_errors():
    """Catches booleans taken as numbers (sprung_mass=True is a 1 kg body) and objects of the wrong
    type failing with an AttributeError deep inside the engine."""
    from regen_mj import QuarterCarParams, RunConfig, run
    from regen_mj.control import make_controller
    from regen_mj.controllers import LQR

    with pytest.raises(ParameterError, match="sprung_mass"):
        QuarterCarParams(sprung_mass=True)
    with pytest.raises(ParameterError, match="dt"):
        RunConfig(dt=True)
    with pytest.raises(ParameterError, match="config"):
        run(make_controller("passive", damping=1500.0), "fast")
    with pytest.raises(ParameterError, match="controller"):
        run("passive", RunConfig(duration=0.2, warmup=0.0))
    with pytest.raises(ParameterError, match="q2"):
        LQR(q2=0.0)
    from regen_mj.tune import tune

    with pytest.raises(ParameterError, match="nthread"):
        tune("passive", RunConfig(duration=2.0, warmup=0.5), pop=4, gens=1, nthread=-1)
    with pytest.raises(ParameterError, match="accepted is at most"):
        tune("passive", RunConfig(duration=2.0, warmup=0.5), pop=4, gens=10**20)


@pytest.mark.parametrize("engine", ["native", "full_car"])
def test_every_batched_engine_refuses_float_seeds(engine):
    """Catches a batched engine that truncates seeds=[1.7] to seed 1 (the native and full-car
    batches did, while the numpy quarter-car batch refused it)."""
    from regen_mj import full_car_rollout, native
    from regen_mj.controllers import PassiveDamper
    from regen_mj.errors import ParameterError
    from regen_mj.rollout import RunConfig

    config = RunConfig(duration=0.1, warmup=0.0)
    with pytest.raises(ParameterError, match=r"seeds\[0\] = 1.7"):
        if engine == "native":
            native.run_batch(PassiveDamper(damping=1500.0), config, seeds=[1.7])
        else:
            full_car_rollout.run_full_car_batch(None, config, seeds=[1.7])
    with pytest.raises(ParameterError, match="nsim = 3 but 2 seeds"):
        if engine == "native":
            native.run_batch(PassiveDamper(damping=1500.0), config, seeds=[1, 2], nsim=3)
        else:
            full_car_rollout.run_full_car_batch(None, config, seeds=[1, 2], nsim=3)
