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
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import fcntl
import hashlib
import io
import itertools
import json
import math
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .errors import OutputError, ParameterError, RegenMjError, ServiceError, SimulationError
from .interrupts import interruption
from .validate import MAX_SEED

MANIFEST = "sweep.json"
PARTS = "parts"
RESULTS = "results.parquet"
SUMMARY_CSV = "summary.csv"
SUMMARY_JSON = "summary.json"
LOCK = ".sweep.lock"
DEFAULT_CHUNK = 16  # runs a task (the README's benchmark: overhead below a few % from here on)
MAX_CHUNK = 100_000
MAX_ROWS = 1_000_000  # one sweep's runs: a table of this many rows is still a few hundred MB
MAX_PANELS = 12  # heatmap panels (combinations of the other options) drawn in one figure
DEFAULT_HEATMAP_METRICS = ("sma_rms", "dtl_rms", "power_generated_mean")
SPEC_TABLES = ("sweep", "options", "grid", "runs")
SWEEP_KEYS = ("chunk", "heatmap", "heatmap-metrics", "description")
# Options of `run` that write or print outputs: a sweep writes its own.
OUTPUT_OPTIONS = ("html", "mcap", "force", "json", "quiet", "help")
FILE_OPTIONS = {"vehicle": "vehicle", "weights": "weights", "generator": "generator"}  # dest -> preset kind
TABLE_COLUMNS = ("row", "key", "engine", "error")


# -- the spec ---------------------------------------------------------------------------------
def run_parser() -> argparse.ArgumentParser:
    """The `run` sub-command's parser, whose options a spec names: built as `regen_mj.cli.build_parser`
    builds it (`regen_mj.cli.options.add_run_command`, then --quiet), under a ``regen-mj`` parser."""
    from .argparsing import Parser
    from .cli.options import add_quiet, add_run_command

    parser = Parser(prog="regen-mj")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser, title="commands",
                                metavar="COMMAND")
    run = add_run_command(sub)
    add_quiet(parser)
    return run


@dataclass(frozen=True)
class Option:
    """One `run` option a spec may name: ``flag`` (--road-class), ``dest`` (road_class)."""

    flag: str
    dest: str
    is_switch: bool  # store_true: the spec gives true or false


def run_options(parser: argparse.ArgumentParser | None = None) -> dict[str, Option]:
    """Spec name (the flag without ``--``, e.g. ``road-class``) -> Option, for every `run` option
    but the outputs (`OUTPUT_OPTIONS`)."""
    parser = parser or run_parser()
    options = {}
    for action in parser._actions:
        long = [s for s in action.option_strings if s.startswith("--")]
        if not long or action.dest in OUTPUT_OPTIONS:
            continue
        name = long[0][2:]
        options[name] = Option(long[0], action.dest, isinstance(action, argparse._StoreTrueAction))
    return options


@dataclass(frozen=True)
class Spec:
    """A validated sweep spec: the runs (``rows``: spec name -> TOML value) and the settings."""

    path: str
    rows: list[dict[str, Any]]
    chunk: int
    heatmap: tuple[str, str] | None  # dest names
    heatmap_metrics: tuple[str, ...]
    description: str
    document: dict[str, Any]  # the TOML as read (the manifest stores it)


def _scalar_ok(value: Any) -> bool:
    return isinstance(value, (str, int, float, bool)) and not (isinstance(value, float) and not math.isfinite(value))


def load_spec(path: str | os.PathLike) -> Spec:
    """Read and check a spec file (docs/sweep.md); ParameterError naming the key and what is accepted."""
    from .params import read_toml

    where = f"sweep spec {str(path)!r}"
    document = read_toml(path, "sweep spec")
    options = run_options()
    names = sorted(options)

    def name_of(key: str, table: str) -> str:
        name = key.replace("_", "-") if key.replace("_", "-") in options else key
        if name not in options:
            raise ParameterError(f"{where}: {table} {key!r} is not a run option; accepted are: "
                                 f"{', '.join(names)}")
        return name

    def value_of(name: str, value: Any, table: str) -> Any:
        if options[name].is_switch:
            if not isinstance(value, bool):
                raise ParameterError(f"{where}: {table} {name} = {value!r}: accepted are true or false")
        elif isinstance(value, bool) or not _scalar_ok(value):
            raise ParameterError(f"{where}: {table} {name} = {value!r}: accepted is a string or a "
                                 "finite number (as run's --" + name + " takes)")
        return value

    unknown = sorted(set(document) - set(SPEC_TABLES))
    if unknown:
        raise ParameterError(f"{where}: unknown table {unknown[0]!r}; accepted are: {', '.join(SPEC_TABLES)}")
    for table in ("sweep", "options", "grid"):
        if not isinstance(document.get(table, {}), dict):
            raise ParameterError(f"{where}: [{table}] must be a table")
    settings = document.get("sweep", {})
    bad = sorted(set(settings) - set(SWEEP_KEYS))
    if bad:
        raise ParameterError(f"{where}: [sweep] {bad[0]!r} is unknown; accepted are: {', '.join(SWEEP_KEYS)}")
    chunk = settings.get("chunk", DEFAULT_CHUNK)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or not 1 <= chunk <= MAX_CHUNK:
        raise ParameterError(f"{where}: [sweep] chunk = {chunk!r}: accepted range is an integer from 1 to {MAX_CHUNK}")
    description = settings.get("description", "")
    if not isinstance(description, str):
        raise ParameterError(f"{where}: [sweep] description = {description!r}: accepted is a string")

    fixed = {name_of(k, "[options]"): value_of(name_of(k, "[options]"), v, "[options]")
             for k, v in document.get("options", {}).items()}
    grid: dict[str, list[Any]] = {}
    for key, values in document.get("grid", {}).items():
        name = name_of(key, "[grid]")
        if name == "seed" and isinstance(values, dict):
            values = _seed_range(values, where)
        if not isinstance(values, list) or not values:
            raise ParameterError(f"{where}: [grid] {name} = {values!r}: accepted is a non-empty list of "
                                 "values" + (" or {start = S, count = N}" if name == "seed" else ""))
        if name in fixed:
            raise ParameterError(f"{where}: {name} is in both [options] and [grid]; give it once")
        grid[name] = [value_of(name, v, "[grid]") for v in values]
        if len(set(map(repr, grid[name]))) != len(grid[name]):
            raise ParameterError(f"{where}: [grid] {name} = {values!r} repeats a value")
    entries = document.get("runs", [{}])
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise ParameterError(f"{where}: [[runs]] must be a list of tables (one a run)")
    listed = []
    for k, entry in enumerate(entries, 1):
        table = f"[[runs]] entry {k}"
        converted = {name_of(key, table): value_of(name_of(key, table), v, table) for key, v in entry.items()}
        clash = sorted((set(converted) & set(grid)) | (set(converted) & set(fixed)))
        if clash:
            raise ParameterError(f"{where}: {table} sets {clash[0]}, which [grid] or [options] sets too; give it once")
        listed.append(converted)
    total = len(listed) * math.prod(len(v) for v in grid.values())
    if total > MAX_ROWS:
        raise ParameterError(f"{where}: {total} runs: accepted are at most {MAX_ROWS} a sweep; split it")
    rows = []
    for entry in listed:
        for combo in itertools.product(*grid.values()):
            rows.append({**fixed, **entry, **dict(zip(grid, combo))})

    dest = {name: opt.dest for name, opt in options.items()}
    varying = varying_options(rows)
    heatmap_names = settings.get("heatmap")
    heatmap: tuple[str, str] | None = None
    if heatmap_names is None:
        axes = [n for n in varying if n != "seed"]
        heatmap = (dest[axes[0]], dest[axes[1]]) if len(axes) >= 2 else None
    else:
        if not (isinstance(heatmap_names, list) and len(heatmap_names) == 2
                and all(isinstance(n, str) for n in heatmap_names)):
            raise ParameterError(f"{where}: [sweep] heatmap = {heatmap_names!r}: accepted are two option names")
        chosen = []
        for n in heatmap_names:
            name = n.replace("_", "-")
            if name not in varying or name == "seed" or name in [c for c in chosen]:
                raise ParameterError(
                    f"{where}: [sweep] heatmap axis {n!r}: accepted are two different options that vary "
                    f"across the runs, other than seed: {', '.join(v for v in varying if v != 'seed') or 'none vary'}")
            chosen.append(name)
        heatmap = (dest[chosen[0]], dest[chosen[1]])
    metrics = settings.get("heatmap-metrics", list(DEFAULT_HEATMAP_METRICS))
    known = known_metrics()
    if not (isinstance(metrics, list) and metrics and all(isinstance(m, str) for m in metrics)):
        raise ParameterError(f"{where}: [sweep] heatmap-metrics = {metrics!r}: accepted is a list of metric names")
    full_car = any(row.get("model") == "full_car" for row in rows)
    for m in metrics:
        if m not in known and not full_car:  # the full car's per-corner names are checked when drawn
            raise ParameterError(f"{where}: [sweep] heatmap-metrics {m!r} is not a metric of run; "
                                 f"accepted are: {', '.join(known)}")
    return Spec(str(path), rows, chunk, heatmap, tuple(metrics), description, document)


def _seed_range(table: dict[str, Any], where: str) -> list[int]:
    start, count = table.get("start", 0), table.get("count")
    extra = sorted(set(table) - {"start", "count"})
    ok = (not extra and all(isinstance(v, int) and not isinstance(v, bool) for v in (start, count))
          and start >= 0 and 1 <= count <= MAX_ROWS and start + count - 1 <= MAX_SEED)
    if not ok:
        raise ParameterError(f"{where}: [grid] seed = {table!r}: accepted is {{start = S, count = N}} with "
                             f"integers S >= 0 and 1 <= N <= {MAX_ROWS}, S + N - 1 <= {MAX_SEED}")
    return list(range(start, start + count))


def varying_options(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Spec names whose value differs between runs (absent counts as a value), in spec order."""
    names: list[str] = []
    for row in rows:
        names.extend(n for n in row if n not in names)
    return [n for n in names if len({repr(row.get(n)) for row in rows}) > 1]


def known_metrics() -> tuple[str, ...]:
    """The metric names of a quarter-car `run --json`."""
    from .comfort import COMFORT_KEYS
    from .metrics import METRIC_KEYS

    return tuple(METRIC_KEYS) + tuple(COMFORT_KEYS)


def argv_of(row: dict[str, Any], options: dict[str, Option]) -> list[str]:
    """The `run` command line of one spec row (floats as repr: exact)."""
    argv = []
    for name, value in row.items():
        if options[name].is_switch:
            if value:
                argv.append(options[name].flag)
        else:
            argv += [options[name].flag, repr(value) if isinstance(value, float) else str(value)]
    return argv


# -- planning: every run parsed and checked as `run` does, before any work -----------------------
@dataclass
class Item:
    """Runs of one task that share a model: a batch over ``seeds`` (quarter car) or one run
    (``runner``, the full car). What a worker receives: everything it needs, no file paths."""

    rows: list[int]
    engine: str  # native | python | full_car
    controller: Any = None
    config: Any = None
    vehicle: Any = None
    seeds: list[int] = field(default_factory=list)
    runner: Callable[[Any], Any] | None = None


@dataclass
class Group:
    """Runs that differ only in their seed (one model): ``rows`` indices, their seeds."""

    rows: list[int]
    seeds: list[int]
    engine: str
    controller: Any = None
    config: Any = None
    vehicle: Any = None
    runners: list[Callable[[Any], Any]] = field(default_factory=list)


@dataclass
class Plan:
    """The checked runs: per row its key and option columns, the groups that batch."""

    spec: Spec
    keys: list[str]
    columns: list[dict[str, Any]]  # per row: dest -> parsed value of the options the spec gives
    groups: list[Group]
    option_dests: list[str]


def _file_digest(dest: str, value: str | None) -> str | None:
    """sha256 of what a file option's file holds (a shipped name and its path alike); None where it
    cannot be read (run's own checks report the file). A vehicle is hashed as read: its ``base``
    chain merged, a generator file it names by its contents."""
    if not value:
        return None
    from .presets import is_name, resolve

    try:
        path = Path(resolve(FILE_OPTIONS[dest], value))
        if dest != "vehicle":
            return hashlib.sha256(path.read_bytes()).hexdigest()
        from .params import vehicle_table

        table = vehicle_table(path)
        generator = table.get("elemrd", {}).get("generator") if isinstance(table.get("elemrd"), dict) else None
        if isinstance(generator, str):  # relative to the vehicle file, as load_vehicle reads it
            named = resolve("generator", generator) if is_name(generator) else path.parent / generator
            table["elemrd"]["generator"] = {"sha256": hashlib.sha256(Path(named).read_bytes()).hexdigest()}
        return hashlib.sha256(json.dumps(table, sort_keys=True, default=repr).encode()).hexdigest()
    except (OSError, RegenMjError, ValueError, TypeError):
        return None


def _canonical_load(text: str) -> str:
    """--load as `params.elemrd_params_for_load` reads it: ``open``, ``matched`` or ohms as a float."""
    key = text.strip().lower()
    if key in ("open", "matched"):
        return key
    try:
        ohms = float(key)
    except ValueError:
        return text  # run's own check reports it
    return "open" if ohms == math.inf else repr(ohms)


def canonical(values: dict[str, Any], files: dict[str, str | None]) -> dict[str, Any]:
    """A run's parsed options as `run` reads them, so that two spellings of one run are one run
    (docs/sweep.md): the road class in capitals, ``--load`` spelt one way, no ``--controller``
    (and no ``--weights``) as passive, and a file option by its contents (``files``: dest ->
    `_file_digest`; no ``--vehicle`` is the shipped default one)."""
    out = dict(values)
    if isinstance(out.get("road_class"), str):
        out["road_class"] = out["road_class"].strip().upper()  # as RoadSpec reads it
    if isinstance(out.get("load"), str):
        out["load"] = _canonical_load(out["load"])
    if out.get("controller") is None and not out.get("weights"):
        out["controller"] = "passive"  # run's default without --weights
    for dest, digest in files.items():
        if digest is not None:
            out[dest] = {"sha256": digest}
    return out


def _row_error(spec: Spec, index: int, row: dict[str, Any], exc: Exception) -> ParameterError:
    from .argparsing import UsageError

    text = exc.detail if isinstance(exc, UsageError) else str(exc)  # the spec's run, not run --help
    text = text[len("regen-mj: error: "):] if text.startswith("regen-mj: error: ") else text
    shown = ", ".join(f"{k} = {v!r}" for k, v in row.items())
    error = ParameterError(f"sweep spec {spec.path!r}, run {index + 1} ({shown}): {text}")
    return error


def plan(spec: Spec) -> Plan:
    """Parse and check every run with `run`'s code (regen_mj.cli); ParameterError (exit 2)
    naming the run and the value otherwise. Runs that differ only in the seed form a group."""
    from .cli.full_car import is_full_car, prepare_run, refuse_full_car_options
    from .cli.options import check_current, controller_of, native_runner, refuse_unused_elemrd, run_config, vehicle_of

    parser = run_parser()
    options = run_options(parser)
    keys, columns = [], []
    groups: dict[str, Group] = {}
    digests: dict[tuple[str, str], str | None] = {}
    seen: dict[str, int] = {}
    for index, row in enumerate(spec.rows):
        try:
            args = parser.parse_args(argv_of(row, options))
        except ParameterError as exc:
            raise _row_error(spec, index, row, exc) from None
        given = {options[name].dest for name in row}
        values = {k: v for k, v in sorted(vars(args).items()) if k not in OUTPUT_OPTIONS}
        files = {}
        for dest in FILE_OPTIONS:
            value = values.get(dest) or ("default" if dest == "vehicle" else None)  # run's default vehicle
            if value:
                if (dest, value) not in digests:
                    digests[dest, value] = _file_digest(dest, value)
                files[dest] = digests[dest, value]
        read_as = canonical(values, files)
        keys.append(hashlib.sha256(json.dumps(read_as, sort_keys=True, default=repr).encode()).hexdigest()[:24])
        if keys[-1] in seen:  # a row is identified by its run: a repeat would be one run twice
            first = spec.rows[seen[keys[-1]]]
            spelt = [f"{n} = {row[n]!r}" + (f" and {first[n]!r}" if n in first else " and its default")
                     for n in row if repr(row[n]) != repr(first.get(n))]
            spelt += [f"{n} = {first[n]!r} and its default" for n in first if n not in row]
            raise _row_error(spec, index, row, ParameterError(
                f"the same run as run {seen[keys[-1]] + 1}"
                + (f" ({'; '.join(spelt)} are read alike)" if spelt else "")
                + "; accepted are distinct runs (vary the seed)"))
        seen[keys[-1]] = index
        # the table shows the run as read (road class C for c), files as named (name or path)
        columns.append({dest: values[dest] if dest in FILE_OPTIONS else read_as[dest] for dest in sorted(given)})
        group_key = json.dumps({k: v for k, v in read_as.items() if k != "seed"}, sort_keys=True, default=repr)
        group = groups.get(group_key)
        try:
            if is_full_car(args):
                _, _, _, _, runner = prepare_run(args)
                if group is None:
                    group = groups[group_key] = Group([], [], "full_car")
                group.runners.append(runner)
            elif group is None:
                refuse_full_car_options(args)
                refuse_unused_elemrd(args)
                vehicle = vehicle_of(args)
                config = run_config(args, vehicle)
                check_current(args.current, vehicle)
                controller = controller_of(args, vehicle)
                engine = "python" if native_runner(args, controller, config, vehicle) is None else "native"
                group = groups[group_key] = Group([], [], engine, controller, config, vehicle)
        except ParameterError as exc:
            raise _row_error(spec, index, row, exc) from None
        group.rows.append(index)
        group.seeds.append(int(args.seed))
    dests = []
    for column in columns:
        dests.extend(d for d in column if d not in dests)
    return Plan(spec, keys, columns, list(groups.values()), dests)


def tasks_of(plan_: Plan, todo: set[int], chunk: int) -> list[list[Item]]:
    """The rows ``todo`` packed into tasks of at most ``chunk`` runs, in row order within groups
    (deterministic: the same rows give the same tasks). A group's rows split into batches of at
    most ``chunk``; small batches of several groups share a task."""
    tasks: list[list[Item]] = []
    current: list[Item] = []
    size = 0
    for group in plan_.groups:
        picked = [(r, s, k) for k, (r, s) in enumerate(zip(group.rows, group.seeds)) if r in todo]
        pieces = ([picked[i:i + chunk] for i in range(0, len(picked), chunk)] if group.engine != "full_car"
                  else [[p] for p in picked])
        for piece in pieces:
            if size + len(piece) > chunk and current:
                tasks.append(current)
                current, size = [], 0
            rows = [r for r, _, _ in piece]
            if group.engine == "full_car":
                item = Item(rows, "full_car", runner=group.runners[piece[0][2]])
            else:
                item = Item(rows, group.engine, group.controller,
                            group.config, group.vehicle, [s for _, s, _ in piece])
            current.append(item)
            size += len(piece)
    if current:
        tasks.append(current)
    return tasks


# -- the work (runs on a worker) ------------------------------------------------------------------
def _batch(item: Item, seeds: list[int], nthread: int):
    from . import native, rollout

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


# -- the output folder ----------------------------------------------------------------------------
class Folder:
    """DIR of one sweep: the manifest binds it to one spec and one regen-mj; a lock keeps a second
    sweep out; ``parts/`` holds one Parquet file per finished task.

    `Folder.check` looks without writing (the command checks everything, the Dask connection
    included, before it creates anything); the constructor creates, locks and writes the manifest.
    """

    @staticmethod
    def manifest_of(spec: Spec) -> dict[str, Any]:
        from .distributed import identity

        version, source = identity()
        return {"command": "regen-mj sweep", "spec": spec.document,
                "spec_sha256": hashlib.sha256(json.dumps(spec.document, sort_keys=True).encode()).hexdigest(),
                "regen_mj": version, "source": source, "runs": len(spec.rows)}

    @classmethod
    def check(cls, out: Path, spec: Spec, *, force: bool) -> tuple[bool, bool]:
        """(the folder exists, it holds this sweep: its parts count) without writing anything;
        OutputError for a folder that cannot be this sweep's (files of another command, a sweep of
        another spec or regen-mj without ``force``, a file in its place)."""
        from .files import check_output_dir

        # the lock marks a sweep's folder too: a sweep killed before its manifest was written
        check_output_dir(out, "--out", command="regen-mj sweep", marker=(MANIFEST, LOCK), force=True)
        return out.exists(), cls._same_sweep(out, spec, force=force)

    @classmethod
    def _same_sweep(cls, out: Path, spec: Spec, *, force: bool) -> bool:
        """Whether ``out``'s manifest is this sweep's; OutputError for another one without ``force``."""
        path = out / MANIFEST
        if not path.exists():
            return False
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            old = {}
        manifest = cls.manifest_of(spec)
        same = isinstance(old, dict) and all(old.get(k) == manifest[k] for k in ("spec_sha256", "regen_mj", "source"))
        if not same and not force:
            old = old if isinstance(old, dict) else {}
            what = ("another spec" if old.get("spec_sha256") != manifest["spec_sha256"] else
                    f"regen-mj {old.get('regen_mj')} (source {old.get('source')}), not this "
                    f"{manifest['regen_mj']} (source {manifest['source']})")
            raise OutputError(f"--out {str(out)!r} holds a sweep of {what}; name a new folder, or pass "
                              "--force to discard its results and start again")
        return same

    def __init__(self, out: Path, spec: Spec, *, force: bool):
        _, same = self.check(out, spec, force=force)
        self.out, self.parts = out, out / PARTS
        self.parts.mkdir(parents=True, exist_ok=True)
        self._lock = open(out / LOCK, "a")  # noqa: SIM115 - held for the life of the sweep
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise OutputError(f"--out {str(out)!r}: another regen-mj sweep is writing this folder") from None
        try:
            same = self._same_sweep(out, spec, force=force)  # again, under the lock
        except BaseException:
            self.close()
            raise
        if not same:
            self.clear()
        from .files import write_atomic

        write_atomic(out / MANIFEST, (json.dumps(self.manifest_of(spec), indent=1, sort_keys=True) + "\n").encode())
        for stale in self.parts.iterdir():  # temporaries of a killed run (we hold the lock)
            if stale.name.endswith(".partial"):
                stale.unlink(missing_ok=True)

    def discard(self) -> None:
        """Remove what the constructor created in a folder that did not exist (a sweep that failed
        before its first part leaves nothing behind)."""
        self.close()
        for path in (self.out / MANIFEST, self.out / LOCK):
            path.unlink(missing_ok=True)
        for path in (self.parts, self.out):
            try:
                path.rmdir()  # only if empty: never a file that someone else put there
            except OSError:
                pass

    def clear(self) -> None:
        for path in self.parts.glob("*.parquet"):
            path.unlink()
        for name in (RESULTS, SUMMARY_CSV, SUMMARY_JSON):
            (self.out / name).unlink(missing_ok=True)
        for path in self.out.glob("heatmap_*.png"):
            path.unlink()

    def close(self) -> None:
        if not self._lock.closed:
            self._lock.close()  # releases the flock

    def read_parts(self):
        """(tables, metadata of each) of the finished parts."""
        import pyarrow.parquet as pq

        tables, meta = [], []
        for path in sorted(self.parts.glob("*.parquet")):
            try:
                table = pq.read_table(path)
            except Exception as exc:  # a part is only ever published whole: this is damage
                raise OutputError(f"{str(path)!r} cannot be read ({exc}); remove it and run again to "
                                  "recompute its runs") from None
            tables.append(table)
            raw = (table.schema.metadata or {}).get(b"regen_mj_task", b"{}")
            meta.append({"file": path.name, **json.loads(raw)})
        return tables, meta

    def write_part(self, table) -> Path:
        import pyarrow.parquet as pq

        from .files import write_atomic

        keys = sorted(table.column("key").to_pylist())
        name = hashlib.sha256("\n".join(keys).encode()).hexdigest()[:20] + ".parquet"
        buffer = io.BytesIO()
        pq.write_table(table, buffer)
        return write_atomic(self.parts / name, buffer.getvalue())


def _part_table(plan_: Plan, result: dict[str, Any], meta: dict[str, Any]):
    import pyarrow as pa

    records = []
    for row, metrics, error in result["rows"]:
        record: dict[str, Any] = {"row": row, "key": plan_.keys[row]}
        record.update({d: plan_.columns[row].get(d) for d in plan_.option_dests})
        record["engine"] = meta["engines"][row]
        record["error"] = error
        record.update(metrics)
        records.append(record)
    names = list(dict.fromkeys(k for record in records for k in record))  # from_pylist reads row 0's keys only
    table = pa.Table.from_pylist([{k: record.get(k) for k in names} for record in records])
    fields = []
    for f in table.schema:  # metrics as float64 (an int-valued metric or an all-null one alike)
        numeric = f.name not in plan_.option_dests and f.name not in TABLE_COLUMNS
        fields.append(pa.field(f.name, pa.float64()) if numeric else
                      pa.field(f.name, pa.string()) if f.name in ("engine", "error", "key") else f)
    table = table.cast(pa.schema(fields))
    info = {k: v for k, v in meta.items() if k != "engines"}
    return table.replace_schema_metadata({b"regen_mj_task": json.dumps(info).encode()})


def _combine(tables):
    import pyarrow as pa

    if not tables:
        return None
    table = pa.concat_tables(tables, promote_options="permissive")
    return table.sort_by("row")


# -- summary and figures ---------------------------------------------------------------------------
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

    from .files import write_atomic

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
    from .metrics import REGIME_KEYS, REGIME_WARNING_FRACTION

    columns = [c for c in table.column_names if any(c.startswith(k) for k in REGIME_KEYS)]
    values = {c: table.column(c).to_pylist() for c in columns}
    out = []
    for i, row in enumerate(table.column("row").to_pylist()):
        over = {c: v[i] for c, v in values.items()
                if v[i] is not None and math.isfinite(v[i]) and v[i] > REGIME_WARNING_FRACTION}
        if over:
            out.append({"row": int(row), "fractions": over})
    return out


def _write_summary(folder: Folder, plan_: Plan, table, meta: list[dict[str, Any]],
                   session: dict[str, Any]) -> dict[str, Any]:
    import csv

    from .files import write_atomic
    from .serialize import jsonable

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


# -- the driver -------------------------------------------------------------------------------------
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
            from .distributed import parse_address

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
    from .progress import Progress

    plan_ = plan(spec)
    existed, same = Folder.check(out, spec, force=force)
    state["kept"] = len(_done_keys(out / PARTS, plan_)) if same else 0  # a resume: those need no cluster
    with contextlib.ExitStack() as stack:
        client = None
        if address is not None and state["kept"] < len(spec.rows):
            from .distributed import connect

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
                table = _part_table(plan_, result, info)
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
                        from .distributed import connect

                        client = stack.enter_context(connect(address))
                    session["workers"] = _run_on_dask(client, tasks, 1 if nthread is None else nthread, finished)
            finally:
                bar.close()
        except BaseException:  # an error or an interruption before the first part: leave nothing behind
            if not existed and not any(folder.parts.glob("*.parquet")):
                folder.discard()
            raise
        session["wall_s"] = time.perf_counter() - start
        session["runs_per_s"] = session["computed"] / session["wall_s"] if session["computed"] else None
        tables, meta = folder.read_parts()  # what is on disk is the result
        table = _combine(tables)
        wanted = set(plan_.keys)
        if table is None or set(table.column("key").to_pylist()) < wanted:
            raise OutputError(f"--out {str(out)!r}: runs are missing after the sweep (a part was removed?)")
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        from .files import write_atomic

        table = table.filter(pc.is_in(table.column("key"), value_set=pa.array(sorted(wanted))))
        if table.num_rows != len(wanted):
            raise OutputError(f"--out {str(out)!r}: {table.num_rows} rows for {len(wanted)} runs (duplicated parts)")
        buffer = io.BytesIO()
        pq.write_table(table, buffer)
        write_atomic(folder.out / RESULTS, buffer.getvalue())
        return _write_summary(folder, plan_, table, meta, session)


def _done_keys(parts: Path, plan_: Plan) -> set[str]:
    """The keys of ``plan_``'s runs that the part files in ``parts`` hold (read-only)."""
    import pyarrow.parquet as pq

    keys: set[str] = set()
    for path in sorted(parts.glob("*.parquet")):
        try:
            keys.update(pq.read_table(path, columns=["key"]).column("key").to_pylist())
        except Exception:  # damage: the locked read (Folder.read_parts) reports it
            continue
    return keys & set(plan_.keys)


# Dask's own errors of a lost scheduler or connection (not a task's error: those are re-raised).
_LOST = ("CancelledError", "FutureCancelledError", "CommClosedError", "StreamClosedError")


def _lost_cluster(exc: BaseException) -> ServiceError | None:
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


def _run_on_dask(client, tasks: list[list[Item]], nthread: int,
                 finished: Callable[[dict[str, Any], int, str], None]) -> int:
    """Submit every task to the cluster; write each part as its task finishes. Returns the
    worker count. A task that keeps killing workers (Dask's KilledWorker) or a lost scheduler
    is a ServiceError (the finished parts are kept), whichever Dask call notices it first."""
    from distributed import as_completed

    from .distributed import checked_call, reschedules, task_context, worker_count

    expected = task_context()
    session = uuid.uuid4().hex[:8]
    futures = []

    def dask_call(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            lost = _lost_cluster(exc)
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
