"""Work on a Dask cluster (``--dask ADDRESS`` of ``sweep``, ``tune`` and ``generator study``).

``--dask local:N`` starts a `distributed.LocalCluster` of N worker processes (one thread each)
bound to 127.0.0.1 and stops it afterwards; ``--dask tcp://HOST:PORT`` (or ``HOST:PORT``)
connects to a running scheduler (docs/sweep.md shows how to start one and its workers). Without
``--dask`` the commands run as before, with no Dask import.

Every worker must run the same regen-mj: `connect` compares each worker's version and source
fingerprint (a hash of the installed package's code and data, `fingerprint`) with this
process's and refuses a mismatched worker (`ServiceError`, naming it); each task checks again
where it runs (`checked_call`), so a worker that joins later cannot slip in, and runs with the
client's BLAS thread count. Results are then bit-identical to a local run: the same functions run
on the same inputs with the same arithmetic (on the same kind of CPU: another CPU may pick another
BLAS kernel).

`executor` gives a ``concurrent.futures``-style pool over a cluster, for the commands that already
use one (tune, generator study): ``submit(fn, *args)`` returns a future with ``.result()``.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from .errors import ParameterError, ServiceError

# A local cluster larger than a few workers per core only adds contention (and 10**6 would not start).
MAX_LOCAL_WORKERS = 4 * (os.cpu_count() or 1)
_FINGERPRINTED = (".py", ".toml", ".xml", ".c", ".h")  # what decides a result (not the built .so)
_fingerprint: list[str] = []


def fingerprint() -> str:
    """Hash (sha256, 16 hex digits) of the installed regen_mj package's sources and data files:
    equal on two machines when they run the same code on the same parameters."""
    if not _fingerprint:
        root = Path(__file__).resolve().parent
        digest = hashlib.sha256()
        for path in sorted(p for p in root.rglob("*") if p.suffix in _FINGERPRINTED and p.is_file()
                           and "__pycache__" not in p.parts):
            digest.update(path.relative_to(root).as_posix().encode() + b"\0")
            digest.update(path.read_bytes() + b"\0")
        _fingerprint.append(digest.hexdigest()[:16])
    return _fingerprint[0]


def identity() -> tuple[str, str]:
    """(regen-mj version, source fingerprint) of this process."""
    from . import __version__

    return __version__, fingerprint()


class VersionMismatch(ServiceError):
    """A worker runs another regen-mj than the client."""


def task_context() -> dict[str, Any]:
    """What `checked_call` needs from the client: its regen-mj identity and its BLAS thread count."""
    from threadpoolctl import threadpool_info

    blas = [i["num_threads"] for i in threadpool_info() if i.get("user_api") == "blas"]
    return {"identity": identity(), "blas_threads": max(blas) if blas else None}


def checked_call(context: dict[str, Any], fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """On a worker: ``fn(*args, **kwargs)`` if this worker runs the client's regen-mj
    (`task_context`), else VersionMismatch.

    It runs with the client's BLAS thread count: a Dask nanny starts workers with
    OPENBLAS_NUM_THREADS=1, and a BLAS reduction split over another number of threads adds in
    another order (the generator FEM's forces moved by 7e-15 N), so results would not be the
    local run's bits."""
    here, expected = identity(), tuple(context["identity"])
    if here != expected:
        raise VersionMismatch(_mismatch_text("this worker", here, expected))
    if context.get("blas_threads") is None:
        return fn(*args, **kwargs)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=int(context["blas_threads"]), user_api="blas"):
        return fn(*args, **kwargs)


def _mismatch_text(worker: str, found: tuple[str, str], expected: tuple[str, str]) -> str:
    return (f"--dask: {worker} runs regen-mj {found[0]} (source {found[1]}), the client "
            f"regen-mj {expected[0]} (source {expected[1]}): install the same regen-mj on every "
            "worker (docs/sweep.md)")


@dataclass(frozen=True)
class Address:
    """A parsed ``--dask`` value: ``local`` workers on this machine, or a scheduler ``address``."""

    text: str
    local_workers: int | None = None  # N of local:N
    address: str | None = None  # tcp://host:port


def parse_address(text: str) -> Address:
    """``local:N`` (1 <= N <= MAX_LOCAL_WORKERS) or ``[tcp://]HOST:PORT``; ParameterError otherwise."""
    accepted = (f"accepted are local:N (N workers on this machine, 1 to {MAX_LOCAL_WORKERS}) or a "
                "scheduler address tcp://HOST:PORT")
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"--dask {text!r}: {accepted}")
    text = text.strip()
    if text.startswith("local"):
        match = re.fullmatch(r"local:(\d{1,6})", text)
        if not match or not 1 <= int(match.group(1)) <= MAX_LOCAL_WORKERS:
            raise ParameterError(f"--dask {text!r}: {accepted}")
        return Address(text, local_workers=int(match.group(1)))
    address = text if "://" in text else f"tcp://{text}"
    match = re.fullmatch(r"(tcp|tls)://([A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:.]+\]):(\d{1,5})", address)
    if not match or not 0 < int(match.group(3)) < 65536:
        raise ParameterError(f"--dask {text!r}: {accepted}")
    return Address(text, address=address)


def connect_timeout() -> float:
    """How long to wait for a remote scheduler, and then for its first worker [s]: Dask's
    ``distributed.comm.timeouts.connect`` (30 s unless configured, e.g. with the environment
    variable ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``). Dask retries a refused connection
    until then: a scheduler started at the same time as the command is waited for."""
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), "s"))


# Dask's own log records (a worker lost, a reconnect, and, when the scheduler goes, the client's
# cancelled reconnect logged at ERROR with a 30-line traceback) would come before the command's
# one-line error: the commands report what matters, so nothing of Dask's logging is shown.
_SILENT = logging.CRITICAL + 1
_DASK_LOGGERS = ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker",
                 "distributed.core", "distributed.client", "distributed.comm", "distributed.batched",
                 "distributed.utils", "distributed.deploy", "distributed.process", "tornado",
                 "tornado.application", "tornado.general")


def _quiet_logs() -> None:
    """Silence Dask's (and its Tornado's) loggers in this process, those created later included
    (a child without a level of its own takes its parent's)."""
    names = set(_DASK_LOGGERS) | {name for name in logging.root.manager.loggerDict
                                  if name.startswith(("distributed.", "tornado."))}
    for name in names:
        logging.getLogger(name).setLevel(_SILENT)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Ctrl-C and SIGTERM wait until the block ends, then raise (a second one raises at once).

    Starting or stopping a LocalCluster is a sequence of asyncio steps in Dask's loop thread; an
    interruption raised in the middle leaves a half-built cluster that Dask's own atexit hook then
    fails to close, with tracebacks (measured: SIGTERM 6 s into ``sweep --dask local:2``)."""
    import signal
    import threading

    from .interrupts import Terminated

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []

    def later(signum: int, frame) -> None:  # noqa: ARG001 - signal handler signature
        if received:  # asked twice: stop now
            raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
        received.append(signum)

    watched = [signal.SIGTERM] + ([signal.SIGINT] if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN else [])
    previous = {signum: signal.signal(signum, later) for signum in watched}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if received:  # the block ended (even with an error): now the interruption, through the
            handler = previous.get(received[0])  # handler that was there (it records it)
            if callable(handler):
                handler(received[0], None)
            raise Terminated() if received[0] == signal.SIGTERM else KeyboardInterrupt()


@contextlib.contextmanager
def connect(text: str | Address) -> Iterator[Any]:
    """A `distributed.Client` for ``--dask``; a local cluster is started and, on exit, stopped.

    Raises ParameterError (a malformed address), ServiceError (the scheduler cannot be reached,
    it has no worker, or a worker runs another regen-mj).
    """
    address = parse_address(text) if isinstance(text, str) else text
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError("--dask needs dask.distributed: pip install 'dask[distributed]'") from None
    _quiet_logs()
    cluster = None
    client = None
    try:
        if address.local_workers is not None:
            try:
                with _signals_deferred():  # a half-started cluster cannot be stopped cleanly
                    # Port 0: a free port each (a second cluster on the machine does not clash on 8787).
                    # Workers log only CRITICAL: a task's error reaches the client, and an interrupted
                    # command's workers would print the scheduler's going as tracebacks.
                    cluster = LocalCluster(n_workers=address.local_workers, threads_per_worker=1,
                                           processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                           silence_logs=logging.CRITICAL)
                    client = Client(cluster)
            except RuntimeError as exc:  # a worker process did not start
                raise ServiceError(f"--dask {address.text!r}: the local cluster did not start ({exc}; "
                                   "a script that starts one needs if __name__ == '__main__':)") from None
        else:
            timeout = connect_timeout()
            try:
                client = Client(address.address, timeout=timeout)
            except (OSError, TimeoutError) as exc:
                raise ServiceError(f"--dask {address.text!r}: cannot reach the scheduler at "
                                   f"{address.address} ({exc})") from None
            try:
                client.wait_for_workers(1, timeout=timeout)
            except TimeoutError:
                raise ServiceError(f"--dask {address.text!r}: the scheduler has no worker after "
                                   f"{timeout:g} s; start one with dask worker "
                                   f"{address.address}") from None
        check_workers(client)
        yield client
    finally:
        with _signals_deferred():  # stopped whole, even when a signal ended the work
            if client is not None:
                with contextlib.suppress(Exception):
                    client.close()
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close()


def check_workers(client: Any) -> None:
    """ServiceError naming the first worker whose regen-mj differs from this process's."""
    expected = identity()
    try:
        found = client.run(identity)
    except ImportError as exc:  # the worker cannot even import regen_mj
        raise ServiceError(f"--dask: a worker cannot import regen_mj ({exc}): install the same "
                           "regen-mj on every worker (docs/sweep.md)") from None
    for worker, here in sorted(found.items()):
        if tuple(here) != expected:
            raise VersionMismatch(_mismatch_text(f"worker {worker}", tuple(here), expected))


def worker_count(client: Any) -> int:
    """Workers the scheduler has now (at least 1)."""
    return max(len(client.scheduler_info(n_workers=-1).get("workers", {})), 1)


def reschedules(client: Any, key: str) -> int:
    """How many times the scheduler handed task ``key`` to a worker again after a worker that
    held it was lost (0: it ran once). Read from the scheduler's transition log."""
    try:
        story = client.story(key)
    except Exception:  # an old scheduler without stories: say nothing rather than fail the run
        return 0
    assigned = sum(1 for entry in story if len(entry) > 3 and entry[0] == "scheduler"
                   and entry[1] == key and entry[3] == "processing")
    return max(assigned - 1, 0)


class DaskExecutor:
    """A ``concurrent.futures``-like pool on a cluster: ``submit``, ``shutdown``; ``workers`` is
    the cluster's worker count when it was opened. Every task runs through `checked_call`."""

    def __init__(self, address: str | Address):
        self._connection = connect(address)
        self.client = self._connection.__enter__()
        try:
            self.workers = worker_count(self.client)
            self._context = task_context()
        except BaseException:
            self.shutdown()
            raise

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        return self.client.submit(checked_call, self._context, fn, *args, pure=False, **kwargs)

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        """The futures in the order they finish (``concurrent.futures.as_completed``)."""
        from distributed import as_completed

        return iter(as_completed(list(futures)))

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:  # noqa: ARG002
        connection, self._connection = self._connection, None
        if connection is not None:
            connection.__exit__(None, None, None)


def executor(address: str | Address) -> DaskExecutor:
    """`DaskExecutor` for ``--dask ADDRESS`` (see `connect` for the errors)."""
    return DaskExecutor(address)


class LazyExecutor:
    """One `DaskExecutor` for several stages of a command, opened by the first `get` (a stage with
    nothing to compute starts no cluster) and closed by `close` (or the ``with`` block's end): a
    ``local:N`` cluster is started once, however many stages use it."""

    def __init__(self, address: str | Address):
        self.address = parse_address(address) if isinstance(address, str) else address
        self._pool: DaskExecutor | None = None

    def get(self) -> DaskExecutor:
        if self._pool is None:
            self._pool = DaskExecutor(self.address)
        return self._pool

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown()

    def __enter__(self) -> "LazyExecutor":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
