"""One sweep task, on whichever process runs it (here or a Dask worker): batches of the engine
`run` would use, a failing batch again seed by seed.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import time
from typing import Any

from ..errors import SimulationError
from .spec import Item


def _batch(item: Item, seeds: list[int], nthread: int):
    from .. import native, rollout

    config = dataclasses.replace(item.config, seed=seeds[0])
    if item.engine == "native":  # its "all cores" is None; the numpy engine's is 0
        # plugin_sums: the metrics `run` reports without a log (the plugin's sums), bit for bit
        return native.run_batch(item.controller, config, item.vehicle, seeds=seeds,
                                nthread=nthread or None, progress=False, plugin_sums=True)
    return rollout.run_batch(item.controller, config, item.vehicle, seeds=seeds, nthread=nthread,
                             progress=False)


def _metrics(summary: dict[str, Any]) -> dict[str, float]:
    """The numbers of a `run --json` summary (every metric and warmup_skipped_s)."""
    import numpy as np

    return {k: float(v) for k, v in summary.items()
            if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)}


def compute_task(items: list[Item], nthread: int = 1) -> dict[str, Any]:
    """Run one task: {"rows": [(row, metrics, error)], "seconds", "host", "pid"}; ``nthread``
    threads a batch (0: all cores; the results do not depend on it).

    A batch that fails (a SimulationError in one of its runs) is run again seed by seed, so the
    failing run is reported in its row (``error``) and the others keep their metrics."""
    import socket

    start = time.perf_counter()
    out: list[tuple[int, dict[str, float], str | None]] = []
    for item in items:
        item = copy.deepcopy(item)  # a controller keeps no state from an earlier task (as in a process)
        if item.engine == "full_car":
            try:
                out.append((item.rows[0], _metrics(item.runner(None).summary()), None))
            except SimulationError as exc:
                out.append((item.rows[0], {}, str(exc)))
            continue
        try:
            result = _batch(item, item.seeds, nthread)
            out.extend((row, _metrics(result.summary(i)), None) for i, row in enumerate(item.rows))
        except SimulationError:
            for row, seed in zip(item.rows, item.seeds):
                try:
                    out.append((row, _metrics(_batch(item, [seed], nthread).summary(0)), None))
                except SimulationError as exc:
                    out.append((row, {}, str(exc)))
    return {"rows": out, "seconds": time.perf_counter() - start, "host": socket.gethostname(),
            "pid": os.getpid()}
