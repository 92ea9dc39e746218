"""``regen-mj sweep SPEC.toml --out DIR``: a grid (or a list) of `run`s, evaluated in batches.

The spec (docs/sweep.md) names `run` options and their values: ``[options]`` for every run, ``[grid]``
for the Cartesian product, ``[[runs]]`` for a list (each entry crossed with the grid). Every run is
parsed and checked by `run`'s own parser and helpers (`regen_mj.cli`), all before any work, so a
sweep row equals ``regen-mj run --json`` with the same options bit for bit.

Runs that differ only in their seed share a model: they run as one batch of the engine `run`
would use (`regen_mj.native.run_batch` or `regen_mj.rollout.run_batch`, whose simulation i equals
the single run of seed i bit for bit); the full car runs one run at a time. Work is cut into
tasks of at most ``chunk`` runs, run here (default) or on a Dask cluster (``--dask``,
`regen_mj.distributed`).

Each finished task is one Parquet file ``DIR/parts/<hash>.parquet``, written atomically (named by
a hash of its rows' keys; a row's key hashes its parsed options and the contents of the files it
names). A sweep interrupted (Ctrl-C, SIGTERM, kill -9) and started again with the same spec reads
the parts, runs only the rows that are in none, and writes nothing twice. At the end:
``results.parquet`` (one row a run, the tidy table), ``summary.csv`` and ``summary.json`` (mean and
standard error of every metric per cell, what was resumed, what Dask re-ran after a lost worker)
and ``heatmap_<metric>.png`` over two options.

The parts: `spec` (reading the spec, the plan of checked runs, its tasks), `work` (one task, here or
on a worker), `store` (the folder: manifest, lock, parts), `report` (the summary and heatmaps) and
`cluster` (the Dask part); this module holds the driver `sweep` and re-exports their public names.
The command line is `regen_mj.cli.sweep`.
"""

from __future__ import annotations

import contextlib
import io
import os
import time
import uuid
from pathlib import Path
from typing import Any, Callable

from ..errors import OutputError, ParameterError
from ..interrupts import interruption
from .cluster import lost_cluster, run_on_dask
from .report import MAX_PANELS, cells, draw_heatmaps, metric_columns, write_summary
from .spec import (
    DEFAULT_CHUNK, DEFAULT_HEATMAP_METRICS, FILE_OPTIONS, Group, Item, MAX_CHUNK, MAX_ROWS,
    OUTPUT_OPTIONS, Option, Plan, SPEC_TABLES, SWEEP_KEYS, Spec, argv_of, canonical, file_digest,
    known_metrics, load_spec, plan, run_options, run_parser, tasks_of, varying_options,
)
from .store import (
    Folder, LOCK, MANIFEST, PARTS, RESULTS, SUMMARY_CSV, SUMMARY_JSON, TABLE_COLUMNS, combine,
    keys_in_parts, part_table,
)
from .work import compute_task

__all__ = [
    "DEFAULT_CHUNK", "DEFAULT_HEATMAP_METRICS", "FILE_OPTIONS", "Folder", "Group", "Item", "LOCK",
    "MANIFEST", "MAX_CHUNK", "MAX_PANELS", "MAX_ROWS", "OUTPUT_OPTIONS", "Option", "PARTS", "Plan",
    "RESULTS", "SPEC_TABLES", "SUMMARY_CSV", "SUMMARY_JSON", "SWEEP_KEYS", "Spec", "TABLE_COLUMNS",
    "argv_of", "canonical", "cells", "combine", "compute_task", "draw_heatmaps", "file_digest",
    "keys_in_parts", "known_metrics", "load_spec", "lost_cluster", "metric_columns", "part_table",
    "plan", "run_on_dask", "run_options", "run_parser", "sweep", "tasks_of", "varying_options",
    "write_summary",
]


def sweep(spec: Spec | str, out: str | Path, *, dask: str | None = None, nthread: int | None = None,
          force: bool = False, progress: bool | None = None,
          on_part: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Run the sweep into ``out`` (resuming what is there); returns the summary (summary.json).

    ``dask``: None runs the tasks here one after another, else a ``--dask`` address
    (`regen_mj.distributed`). ``nthread``: threads of each batch (default: all cores here, 1 on a
    Dask worker). ``on_part(done, total)``: called after each part is written (tests use it to
    interrupt a sweep).

    Everything is checked before ``out`` is created: the spec, every run, the folder and, with
    ``dask``, the connection to the cluster; a sweep that fails before its first part leaves no
    folder it created. Interrupted at any moment (Ctrl-C, SIGTERM), it raises the interruption
    with a message saying how many runs are kept and where.
    """
    state: dict[str, Any] = {"kept": None, "runs": None}
    try:
        spec = load_spec(spec) if isinstance(spec, (str, os.PathLike)) else spec
        state["runs"] = len(spec.rows)
        if nthread is not None and (isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 0):
            raise ParameterError(f"nthread = {nthread!r}: accepted range is an integer >= 0")
        address = None
        if dask is not None:
            from ..distributed import parse_address

            address = parse_address(dask)  # a bad address is bad input: before any work
        return _sweep(spec, Path(out), address, nthread, force, progress, on_part, state)
    except (Exception, KeyboardInterrupt) as exc:
        interrupt = interruption(exc)  # also one that mujoco's bindings or Dask turned into an error
        if interrupt is None:
            raise
        raise type(interrupt)(_kept(Path(out), state)) from None


def _kept(out: Path, state: dict[str, Any]) -> str:
    """What an interrupted sweep says it keeps (``state``: runs of the spec and runs kept, None
    where the interruption came before they were known)."""
    parts = out / PARTS
    if not parts.is_dir():
        return (f"0{' of ' + str(state['runs']) if state['runs'] else ''} runs are kept (nothing was "
                f"written to {str(out)!r}); run the same command again to start")
    if state["kept"] is None:
        return f"the runs finished earlier are kept in {str(parts)!r}; run the same command again to resume"
    return (f"{state['kept']} of {state['runs']} runs are kept in {str(parts)!r}; run the same command "
            "again to resume")


def _sweep(spec: Spec, out: Path, address, nthread: int | None, force: bool, progress: bool | None,
           on_part: Callable[[int, int], None] | None, state: dict[str, Any]) -> dict[str, Any]:
    from ..progress import Progress

    plan_ = plan(spec)
    existed, same = Folder.check(out, spec, force=force)
    state["kept"] = len(keys_in_parts(out / PARTS, plan_)) if same else 0  # a resume: those need no cluster
    with contextlib.ExitStack() as stack:
        client = None
        if address is not None and state["kept"] < len(spec.rows):
            from ..distributed import connect

            client = stack.enter_context(connect(address))  # unreachable: ServiceError, nothing created
        folder = Folder(out, spec, force=force)
        stack.callback(folder.close)
        try:
            tables, meta = folder.read_parts()
            done_keys = {k for t in tables for k in t.column("key").to_pylist()}
            state["kept"] = len(done_keys & set(plan_.keys))
            todo = {i for i, k in enumerate(plan_.keys) if k not in done_keys}
            tasks = tasks_of(plan_, todo, spec.chunk)
            engines = {r: item.engine for task in tasks for item in task for r in item.rows}
            session = {"id": uuid.uuid4().hex[:12], "dask": None if address is None else address.text,
                       "tasks": len(tasks), "computed": 0, "chunk": spec.chunk}
            bar = Progress(f"sweep ({len(spec.rows)} runs, {len(spec.rows) - len(todo)} done before)",
                           len(todo), unit="runs", enabled=progress)
            start = time.perf_counter()

            def finished(result: dict[str, Any], reschedules: int, worker: str) -> None:
                info = {"engines": engines, "session": session["id"], "reschedules": reschedules,
                        "worker": worker, "seconds": result["seconds"], "runs": len(result["rows"])}
                table = part_table(plan_, result, info)
                folder.write_part(table)
                session["computed"] += table.num_rows
                state["kept"] += table.num_rows
                bar.update(table.num_rows)
                if on_part is not None:
                    on_part(session["computed"], len(todo))

            try:
                if tasks and address is None:
                    threads = 0 if nthread is None else nthread
                    for task in tasks:
                        finished(compute_task(task, threads), 0, "local")
                    session["workers"] = 1
                elif tasks:
                    if client is None:  # parts went missing since the check: connect now
                        from ..distributed import connect

                        client = stack.enter_context(connect(address))
                    session["workers"] = run_on_dask(client, tasks, 1 if nthread is None else nthread, finished)
            finally:
                bar.close()
        except BaseException:  # an error or an interruption before the first part: leave nothing behind
            if not existed and not any(folder.parts.glob("*.parquet")):
                folder.discard()
            raise
        session["wall_s"] = time.perf_counter() - start
        session["runs_per_s"] = session["computed"] / session["wall_s"] if session["computed"] else None
        tables, meta = folder.read_parts()  # what is on disk is the result
        table = combine(tables)
        wanted = set(plan_.keys)
        if table is None or set(table.column("key").to_pylist()) < wanted:
            raise OutputError(f"--out {str(out)!r}: runs are missing after the sweep (a part was removed?)")
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        from ..files import write_atomic

        table = table.filter(pc.is_in(table.column("key"), value_set=pa.array(sorted(wanted))))
        if table.num_rows != len(wanted):
            raise OutputError(f"--out {str(out)!r}: {table.num_rows} rows for {len(wanted)} runs (duplicated parts)")
        buffer = io.BytesIO()
        pq.write_table(table, buffer)
        write_atomic(folder.out / RESULTS, buffer.getvalue())
        return write_summary(folder, plan_, table, meta, session)
