"""The sweep's summary: the cells (mean and spread per option combination), summary.csv/.json,
regime warnings and the heatmaps.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any, Iterable, Sequence

from .spec import Plan
from .store import Folder, SUMMARY_CSV, SUMMARY_JSON, TABLE_COLUMNS


MAX_PANELS = 12  # heatmap panels (combinations of the other options) drawn in one figure


def metric_columns(table, option_dests: Sequence[str]) -> list[str]:
    """The metric columns of a results table (floats that are neither options nor bookkeeping)."""
    import pyarrow as pa

    return [f.name for f in table.schema if pa.types.is_floating(f.type) and f.name not in option_dests
            and f.name not in TABLE_COLUMNS and f.name != "warmup_skipped_s"]


def cells(table, option_dests: Sequence[str]) -> list[dict[str, Any]]:
    """Mean and standard error (sample std / sqrt(n), NaN for n = 1) of every metric over the
    runs of each cell (equal options but the seed), in order of first row."""
    import numpy as np

    cell_dests = [d for d in option_dests if d != "seed"]
    columns = {name: table.column(name).to_pylist() for name in cell_dests}
    metrics = metric_columns(table, option_dests)
    values = {m: table.column(m).to_numpy(zero_copy_only=False).astype(float) for m in metrics}
    order: dict[tuple, list[int]] = {}
    for i in range(table.num_rows):
        order.setdefault(tuple(repr(columns[d][i]) for d in cell_dests), []).append(i)
    out = []
    for rows in order.values():
        cell: dict[str, Any] = {d: columns[d][rows[0]] for d in cell_dests}
        cell["runs"] = len(rows)
        for m in metrics:
            x = values[m][rows]
            x = x[np.isfinite(x)]
            cell[f"{m}_mean"] = float(np.mean(x)) if len(x) else math.nan
            cell[f"{m}_se"] = float(np.std(x, ddof=1) / math.sqrt(len(x))) if len(x) > 1 else math.nan
        out.append(cell)
    return out


def _sorted_values(values: Iterable[Any]) -> list[Any]:
    unique = list(dict.fromkeys(values))
    try:
        return sorted(unique)
    except TypeError:
        return sorted(unique, key=repr)


def draw_heatmaps(out: Path, cell_rows: list[dict[str, Any]], axes: tuple[str, str],
                  metrics: Sequence[str], option_dests: Sequence[str]) -> tuple[list[Path], list[str]]:
    """heatmap_<metric>.png: mean (and standard error) over the seeds of each cell, ``axes[0]``
    across and ``axes[1]`` up; one panel per combination of the other varying options. Returns
    (files written, notes on what was not drawn)."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import write_atomic

    x_name, y_name = axes
    others = [d for d in option_dests if d not in (x_name, y_name, "seed")
              and len({repr(c.get(d)) for c in cell_rows}) > 1]
    panels: dict[tuple, list[dict[str, Any]]] = {}
    for c in cell_rows:
        panels.setdefault(tuple(repr(c.get(d)) for d in others), []).append(c)
    notes, written = [], []
    if len(panels) > MAX_PANELS:
        return [], [f"heatmaps not drawn: {len(panels)} combinations of {', '.join(others)} "
                    f"(at most {MAX_PANELS} panels); fix some of them in [options]"]
    xs = _sorted_values(c.get(x_name) for c in cell_rows)
    ys = _sorted_values(c.get(y_name) for c in cell_rows)
    for metric in metrics:
        if not any(f"{metric}_mean" in c for c in cell_rows):
            notes.append(f"heatmap of {metric!r} not drawn: no run reports it")
            continue
        ncol = min(len(panels), 3)
        nrow = math.ceil(len(panels) / ncol)
        fig, grid = plt.subplots(nrow, ncol, figsize=(1.2 + 0.9 * len(xs) * ncol + 1.2 * ncol,
                                                      1.0 + 0.6 * len(ys) * nrow + 0.8 * nrow),
                                 squeeze=False, constrained_layout=True)
        for k, members in enumerate(panels.values()):
            ax = grid[k // ncol][k % ncol]
            mean = np.full((len(ys), len(xs)), np.nan)
            se = np.full_like(mean, np.nan)
            for c in members:
                i, j = ys.index(c.get(y_name)), xs.index(c.get(x_name))
                mean[i, j] = c.get(f"{metric}_mean", np.nan)
                se[i, j] = c.get(f"{metric}_se", np.nan)
            image = ax.imshow(mean, origin="lower", aspect="auto", cmap="viridis")
            fig.colorbar(image, ax=ax, shrink=0.9, label=metric)
            finite = mean[np.isfinite(mean)]
            middle = (finite.min() + finite.max()) / 2 if finite.size else 0.0
            for i in range(len(ys)):
                for j in range(len(xs)):
                    if np.isfinite(mean[i, j]):
                        text = f"{mean[i, j]:.4g}" + (f"\n±{se[i, j]:.2g}" if np.isfinite(se[i, j]) else "")
                        ax.text(j, i, text, ha="center", va="center", fontsize=7,
                                color="black" if mean[i, j] > middle else "white")
            ax.set_xticks(range(len(xs)), [str(x) for x in xs])
            ax.set_yticks(range(len(ys)), [str(y) for y in ys])
            ax.set_xlabel(x_name)
            ax.set_ylabel(y_name)
            title = ", ".join(f"{d} = {v}" for d, v in zip(others, (members[0].get(d) for d in others)))
            ax.set_title(title or metric, fontsize=9)
        for k in range(len(panels), nrow * ncol):
            grid[k // ncol][k % ncol].axis("off")
        seeds = sorted({int(c["runs"]) for c in cell_rows})
        fig.suptitle(f"{metric}: mean ± standard error over {'/'.join(map(str, seeds))} run(s) a cell",
                     fontsize=10)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=110)
        plt.close(fig)
        written.append(write_atomic(out / f"heatmap_{metric}.png", buffer.getvalue()))
    return written, notes


def _regime_rows(table) -> list[dict[str, Any]]:
    """Runs that spent more than `metrics.REGIME_WARNING_FRACTION` of their time outside the
    model's valid regime (`metrics.REGIME_KEYS`, the full car's per-corner columns too): what
    `run` warns about on stderr, kept per row (``row``, ``fractions``: column -> fraction)."""
    from ..metrics import REGIME_KEYS, REGIME_WARNING_FRACTION

    columns = [c for c in table.column_names if any(c.startswith(k) for k in REGIME_KEYS)]
    values = {c: table.column(c).to_pylist() for c in columns}
    out = []
    for i, row in enumerate(table.column("row").to_pylist()):
        over = {c: v[i] for c, v in values.items()
                if v[i] is not None and math.isfinite(v[i]) and v[i] > REGIME_WARNING_FRACTION}
        if over:
            out.append({"row": int(row), "fractions": over})
    return out


def write_summary(folder: Folder, plan_: Plan, table, meta: list[dict[str, Any]],
                   session: dict[str, Any]) -> dict[str, Any]:
    import csv

    from ..files import write_atomic
    from ..serialize import jsonable

    cell_rows = cells(table, plan_.option_dests)
    buffer = io.StringIO()
    if cell_rows:
        writer = csv.DictWriter(buffer, fieldnames=list(cell_rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(cell_rows)
    write_atomic(folder.out / SUMMARY_CSV, buffer.getvalue().encode())
    figures, notes = ([], ["no heatmap: fewer than two options vary besides the seed"]) \
        if plan_.spec.heatmap is None else draw_heatmaps(folder.out, cell_rows, plan_.spec.heatmap,
                                                         plan_.spec.heatmap_metrics, plan_.option_dests)
    errors = table.column("error").to_pylist()
    regime = _regime_rows(table)
    retried = [{"part": m["file"], "runs": m.get("runs"), "reschedules": m["reschedules"],
                "session": m.get("session")} for m in meta if m.get("reschedules")]
    summary = {
        "spec": plan_.spec.path, "runs": table.num_rows,
        "computed_now": session["computed"], "resumed": table.num_rows - session["computed"],
        "parts": len(meta), "failed_runs": [{"row": int(r), "error": e} for r, e in
                                            zip(table.column("row").to_pylist(), errors) if e],
        "retried": retried,
        "retried_note": ("tasks Dask ran again after a worker was lost (a part is written once, "
                         "when its task succeeds)" if retried else "no task was run again"),
        "session": {k: v for k, v in session.items() if k != "computed"},
        "heatmap_axes": list(plan_.spec.heatmap or ()), "figures": [str(p) for p in figures], "notes": notes,
        "regime_warnings": regime,
        "cells": cell_rows,
    }
    write_atomic(folder.out / SUMMARY_JSON,
                 (json.dumps(jsonable(summary, nan_to_none=True), indent=1, allow_nan=False) + "\n").encode())
    return summary
