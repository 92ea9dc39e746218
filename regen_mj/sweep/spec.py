"""The sweep's spec and plan: reading and checking SPEC.toml, and parsing every run with `run`'s
own parser and helpers (`regen_mj.cli.options`) before any work; the tasks of a plan.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from ..errors import ParameterError, RegenMjError
from ..validate import MAX_SEED


DEFAULT_CHUNK = 16  # runs a task (the README's benchmark: overhead below a few % from here on)
MAX_CHUNK = 100_000
MAX_ROWS = 1_000_000  # one sweep's runs: a table of this many rows is still a few hundred MB
DEFAULT_HEATMAP_METRICS = ("sma_rms", "dtl_rms", "power_generated_mean")
SPEC_TABLES = ("sweep", "options", "grid", "runs")
SWEEP_KEYS = ("chunk", "heatmap", "heatmap-metrics", "description")
# Options of `run` that write or print outputs: a sweep writes its own.
OUTPUT_OPTIONS = ("html", "mcap", "force", "json", "quiet", "help")
FILE_OPTIONS = {"vehicle": "vehicle", "weights": "weights", "generator": "generator"}  # dest -> preset kind


def run_parser() -> argparse.ArgumentParser:
    """The `run` sub-command's parser, whose options a spec names: built as `regen_mj.cli.build_parser`
    builds it (`regen_mj.cli.options.add_run_command`, then --quiet), under a ``regen-mj`` parser."""
    from ..argparsing import Parser
    from ..cli.options import add_quiet, add_run_command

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
    from ..params import read_toml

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
    from ..comfort import COMFORT_KEYS
    from ..metrics import METRIC_KEYS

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


def file_digest(dest: str, value: str | None) -> str | None:
    """sha256 of what a file option's file holds (a shipped name and its path alike); None where it
    cannot be read (run's own checks report the file). A vehicle is hashed as read: its ``base``
    chain merged, a generator file it names by its contents."""
    if not value:
        return None
    from ..presets import is_name, resolve

    try:
        path = Path(resolve(FILE_OPTIONS[dest], value))
        if dest != "vehicle":
            return hashlib.sha256(path.read_bytes()).hexdigest()
        from ..params import vehicle_table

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
    `file_digest`; no ``--vehicle`` is the shipped default one)."""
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
    from ..argparsing import UsageError

    text = exc.detail if isinstance(exc, UsageError) else str(exc)  # the spec's run, not run --help
    text = text[len("regen-mj: error: "):] if text.startswith("regen-mj: error: ") else text
    shown = ", ".join(f"{k} = {v!r}" for k, v in row.items())
    error = ParameterError(f"sweep spec {spec.path!r}, run {index + 1} ({shown}): {text}")
    return error


def plan(spec: Spec) -> Plan:
    """Parse and check every run with `run`'s code (regen_mj.cli); ParameterError (exit 2)
    naming the run and the value otherwise. Runs that differ only in the seed form a group."""
    from ..cli.full_car import is_full_car, prepare_run, refuse_full_car_options
    from ..cli.options import check_current, controller_of, native_runner, refuse_unused_elemrd, run_config, vehicle_of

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
                    digests[dest, value] = file_digest(dest, value)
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
