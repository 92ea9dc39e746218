"""Running the sweep's tasks on Dask (`regen_mj.distributed`): submit, write each part as it
finishes, and Dask's reports of a lost worker or scheduler as one-line ServiceErrors.
"""

from __future__ import annotations

import contextlib
import hashlib
import uuid
from typing import Any, Callable

from ..errors import ServiceError
from .spec import Item
from .work import compute_task


# Dask's own errors of a lost scheduler or connection (not a task's error: those are re-raised).
_LOST = ("CancelledError", "FutureCancelledError", "CommClosedError", "StreamClosedError")


def lost_cluster(exc: BaseException) -> ServiceError | None:
    """The one-line ServiceError for Dask's report of a lost task, scheduler or connection, None
    for anything else (a task's own error, raised again as it is)."""
    detail = " ".join(str(exc).split()) or "no detail"  # one line, whatever Dask's text holds
    if type(exc).__name__ == "KilledWorker":
        return ServiceError(f"--dask: a sweep task was lost with {exc.__class__.__name__} "
                            f"({detail}); the finished parts are kept, run again to resume")
    if type(exc).__name__ in _LOST or isinstance(exc, (OSError, TimeoutError)):
        return ServiceError(f"--dask: the connection to the scheduler was lost ({type(exc).__name__}: "
                            f"{detail}); the finished parts are kept, run again to resume")
    return None


def run_on_dask(client, tasks: list[list[Item]], nthread: int,
                 finished: Callable[[dict[str, Any], int, str], None]) -> int:
    """Submit every task to the cluster; write each part as its task finishes. Returns the
    worker count. A task that keeps killing workers (Dask's KilledWorker) or a lost scheduler
    is a ServiceError (the finished parts are kept), whichever Dask call notices it first."""
    from distributed import as_completed

    from ..distributed import checked_call, reschedules, task_context, worker_count

    expected = task_context()
    session = uuid.uuid4().hex[:8]
    futures = []

    def dask_call(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            lost = lost_cluster(exc)
            if lost is None:
                raise
            raise lost from None

    try:
        for task in tasks:
            digest = hashlib.sha256(repr([item.rows for item in task]).encode()).hexdigest()[:16]
            futures.append(dask_call(client.submit, checked_call, expected, compute_task, task, nthread,
                                     key=f"regen-mj-sweep-{digest}-{session}", pure=False))
        workers = dask_call(worker_count, client)
        completed = dask_call(as_completed, futures)
        while True:
            future = dask_call(next, completed, None)
            if future is None:
                break
            result = dask_call(future.result)
            who = dask_call(client.who_has, future).get(future.key, ())
            finished(result, reschedules(client, future.key), ",".join(who) or "?")
            with contextlib.suppress(Exception):  # a scheduler gone now shows at the next call
                future.release()
    finally:
        with contextlib.suppress(Exception):  # a lost scheduler cannot cancel: the client closes anyway
            client.cancel(futures)
    return workers
