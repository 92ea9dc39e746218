"""The ``regen-mj`` command line: run, compare, rig, analytic, bench.

Bad input exits with status 2 and one line on stderr naming the value and the accepted range;
nothing is written before the input has been checked.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any, Sequence

from .params import ParameterError, VehicleParams, load_vehicle


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise ParameterError(f"{self.prog}: {message}")


def _number(*, strict: bool):
    """argparse type: a finite float > 0 (strict) or >= 0."""
    bound = "> 0" if strict else ">= 0"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(value) and (value > 0 if strict else value >= 0)):
            raise argparse.ArgumentTypeError(f"{text!r}: accepted range is a finite number {bound}")
        return value

    return parse


_positive = _number(strict=True)
_nonnegative = _number(strict=False)


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: accepted range is an integer >= 0")
    return value


def _add_vehicle(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", metavar="FILE", help="TOML with [car] / [elemrd] overrides")
    p.add_argument("--load", default=None,
                   help="generator load: open, matched (Ra = R0) or ohms (default: the --vehicle "
                        "file's load_resistance if it sets one, else matched)")


def _add_road(p: argparse.ArgumentParser, *, analytic: bool = False) -> None:
    p.add_argument("--road-class", default="C", help="ISO 8608 class A-H (default C)")
    p.add_argument("--speed", type=_positive, default=20.0, help="vehicle speed [m/s] (default 20)")
    p.add_argument("--road-convention", default="iso", choices=("iso", "paper"),
                   help="road intensity: ISO 8608 one-sided PSD, or the paper's filter literally")
    p.add_argument("--road-cutoff", type=_nonnegative, default=0.01,
                   help="low cutoff n1 of the filtered road [1/m] (default 0.01; 0 = white velocity)")
    if not analytic:
        p.add_argument("--road-generator", default="filtered", choices=("filtered", "spectral"))


def _add_run(p: argparse.ArgumentParser) -> None:
    _add_road(p)
    _add_vehicle(p)
    p.add_argument("--damping", type=_nonnegative, default=1500.0,
                   help="passive reference damper [N s/m] (default 1500)")
    p.add_argument("--duration", type=_positive, default=60.0, help="simulated time [s] (default 60)")
    p.add_argument("--dt", type=_positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    p.add_argument("--seed", type=_seed, default=0, help="road seed (default 0)")
    p.add_argument("--warmup", type=_nonnegative, default=5.0,
                   help="metrics skip the first WARMUP seconds (default 5)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="regen-mj", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="one rollout on an ISO 8608 road; prints the metrics")
    run.add_argument("--controller", default="passive", help="passive or constant-current (default passive)")
    run.add_argument("--current", type=_nonnegative, default=0.0, help="ELEMRD coil current [A]")
    _add_run(run)

    compare = sub.add_parser(
        "compare", help="passive damper and the ELEMRD at fixed currents on the same road, with theory")
    compare.add_argument("--currents", type=_nonnegative, nargs="+", default=[0.0, 0.5, 1.0, 1.5],
                         help="ELEMRD coil currents [A] (default 0 0.5 1 1.5)")
    _add_run(compare)

    rig = sub.add_parser("rig", help="virtual bench test of the ELEMRD (sinusoidal stroke)")
    rig.add_argument("--current", type=_nonnegative, nargs="+", required=True, help="coil current(s) [A]")
    rig.add_argument("--frequency", type=_positive, required=True, help="[Hz]")
    rig.add_argument("--amplitude", type=_positive, required=True, help="stroke amplitude [m]")
    rig.add_argument("--load", default=None,
                     help="open, matched or ohms (default: the --vehicle file's load_resistance if it "
                          "sets one, else open)")
    rig.add_argument("--vehicle", metavar="FILE", help="TOML with [elemrd] overrides")
    rig.add_argument("--json", action="store_true")
    rig.add_argument("--plot", metavar="FILE", help="write force-displacement/velocity loops (PNG, SVG, PDF)")

    analytic = sub.add_parser("analytic", help="exact stationary RMS of the linear passive car (Lyapunov)")
    _add_road(analytic, analytic=True)
    analytic.add_argument("--damping", type=_nonnegative, default=1500.0, help="[N s/m] (default 1500)")
    analytic.add_argument("--vehicle", metavar="FILE", help="TOML with [car] overrides")
    analytic.add_argument("--modes", action="store_true", help="also print the natural frequencies")
    analytic.add_argument("--json", action="store_true")

    bench = sub.add_parser("bench", help="closed-loop Batch throughput against bare mujoco.rollout")
    bench.add_argument("--nsim", type=int, default=1024, help="simulations (default 1024)")
    bench.add_argument("--duration", type=_positive, default=2.0, help="simulated time [s] (default 2)")
    bench.add_argument("--nthread", type=int, default=0, help="threads (default: all cores)")
    bench.add_argument("--repeats", type=int, default=3)
    bench.add_argument("--json", action="store_true")
    return parser


# -- helpers --------------------------------------------------------------------------------------
def _vehicle(args: argparse.Namespace) -> VehicleParams:
    vehicle = load_vehicle(args.vehicle) if getattr(args, "vehicle", None) else VehicleParams()
    return VehicleParams(car=vehicle.car, elemrd=_elemrd_for_load(args, vehicle, "matched"))


def _elemrd_for_load(args: argparse.Namespace, vehicle: VehicleParams, default: str):
    """The ELEMRD with --load applied; without --load, the file's load_resistance, else ``default``."""
    import tomllib

    from .params import elemrd_params_for_load

    if args.load is not None:
        return elemrd_params_for_load(args.load, vehicle.elemrd)
    if args.vehicle:  # already read and validated by load_vehicle
        table = tomllib.loads(Path(args.vehicle).read_text()).get("elemrd", {})
        if "load_resistance" in table:
            return vehicle.elemrd
    return elemrd_params_for_load(default, vehicle.elemrd)


def _road_spec(args: argparse.Namespace):
    from .road import RoadSpec

    return RoadSpec(
        road_class=args.road_class,
        generator=getattr(args, "road_generator", "filtered"),
        convention=args.road_convention,
        cutoff_spatial_frequency=args.road_cutoff,
    )


def _run_config(args: argparse.Namespace, vehicle: VehicleParams):
    from .model import check_timestep
    from .rollout import RunConfig

    config = RunConfig(
        speed=args.speed, duration=args.duration, dt=args.dt, warmup=args.warmup, seed=args.seed,
        road=_road_spec(args),
    )
    check_timestep(config.dt, vehicle)
    return config


def _check_current(current: float, vehicle: VehicleParams) -> None:
    limit = vehicle.elemrd.max_current
    if not (0 <= current <= limit):
        raise ParameterError(f"current = {current!r} A: accepted range is 0 to {limit} A (the MR limit)")


def _fmt(value: float) -> str:
    if value == 0:
        return "0"
    if abs(value) >= 1000 or abs(value) < 0.01:
        return f"{value:.4g}"
    return f"{value:.4f}" if abs(value) < 10 else f"{value:.2f}"


ROWS = (
    ("sma_rms", "SMA RMS", "m/s^2"),
    ("dtl_rms", "DTL RMS", "N"),
    ("sws_rms", "SWS RMS", "m"),
    ("sws_peak", "SWS peak", "m"),
    ("power_dissipated_mean", "damper power, mean F v", "W"),
    ("power_regen_mean", "regen power (i^2 Ra), mean", "W"),
    ("power_regen_rms", "regen power, RMS", "W"),
    ("power_regen_peak", "regen power, peak", "W"),
    ("force_mr_rms", "MR adjustable force Fa, RMS", "N"),
    ("force_em_rms", "electromagnetic force Fe, RMS", "N"),
    ("power_coil_mean", "MR coil power I^2 R, mean", "W"),
)


def _table(columns: list[tuple[str, dict[str, Any]]]) -> str:
    width = max(len(label) + len(unit) + 3 for _, label, unit in ROWS)
    head = " " * width + "".join(f"{name:>16}" for name, _ in columns)
    lines = [head]
    for key, label, unit in ROWS:
        if not any(key in col for _, col in columns):
            continue
        cells = "".join(f"{_fmt(col[key]) if key in col else '-':>16}" for _, col in columns)
        lines.append(f"{label + ' [' + unit + ']':<{width}}{cells}")
    return "\n".join(lines)


def _describe_run(config, vehicle: VehicleParams) -> str:
    load = vehicle.elemrd.load_resistance
    return (
        f"ISO 8608 class {config.road.road_class} road ({config.road.generator}, {config.road.convention} "
        f"intensity), {config.speed:g} m/s, {config.duration:g} s at dt = {config.dt:g} s, seed "
        f"{config.seed}; RMS over t >= {config.warmup:g} s; generator load "
        f"{'open' if math.isinf(load) else f'{load:g} ohm'}"
    )


# -- commands -------------------------------------------------------------------------------------
def cmd_run(args: argparse.Namespace) -> int:
    from .control import make_controller
    from .rollout import run

    vehicle = _vehicle(args)
    config = _run_config(args, vehicle)
    _check_current(args.current, vehicle)
    if args.controller == "passive":
        controller = make_controller("passive", damping=args.damping)
    elif args.controller == "constant-current":
        controller = make_controller("constant-current", current=args.current,
                                     max_current=vehicle.elemrd.max_current)
    else:
        controller = make_controller(args.controller)
    result = run(controller, config, vehicle, record=False)
    summary = result.summary()
    summary["vehicle"] = dataclasses.asdict(vehicle)
    if args.json:
        print(_dumps(summary))
    else:
        name = controller.describe()["controller"]
        print(_describe_run(config, vehicle))
        print(_table([(name, summary)]))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    import numpy as np

    from .analysis import analytic_report
    from .control import make_controller
    from .rollout import run, run_batch

    vehicle = _vehicle(args)
    config = _run_config(args, vehicle)
    for current in args.currents:
        _check_current(current, vehicle)
    passive = run(make_controller("passive", damping=args.damping), config, vehicle, record=False)
    elemrd = run_batch(
        make_controller("constant-current", current=np.array(args.currents),
                        max_current=vehicle.elemrd.max_current),
        config, vehicle, seeds=[config.seed] * len(args.currents),
    )
    columns = [(f"passive {args.damping:g}", passive.summary())]
    try:
        exact = analytic_report(vehicle.car, args.damping, config.road, config.speed)
        columns.insert(0, ("exact passive", {k: exact[k] for k in ("sma_rms", "dtl_rms", "sws_rms",
                                                                   "power_dissipated_mean")}))
    except ParameterError:
        exact = None  # e.g. zero damping has no stationary state
    for i, current in enumerate(args.currents):
        columns.append((f"ELEMRD {current:g} A", elemrd.summary(i)))
    if args.json:
        print(_dumps({name: col for name, col in columns}))
    else:
        print(_describe_run(config, vehicle))
        print(_table(columns))
        if exact is not None:
            print("exact passive: linear theory (Lyapunov) for the same road spectrum; the simulated "
                  "passive column differs by the finite realisation.")
    return 0


def cmd_rig(args: argparse.Namespace) -> int:
    from .rig import plot_loops, run_rig

    vehicle = load_vehicle(args.vehicle) if args.vehicle else VehicleParams()
    params = _elemrd_for_load(args, vehicle, "open")
    for current in args.current:
        _check_current(current, vehicle)
    if args.plot:
        suffix = Path(args.plot).suffix.lower()
        if suffix not in (".png", ".svg", ".pdf"):
            raise ParameterError(f"--plot {args.plot!r}: accepted file types are .png, .svg, .pdf")
        if not Path(args.plot).resolve().parent.is_dir():
            raise ParameterError(f"--plot {args.plot!r}: folder does not exist")
    runs = [run_rig(params, current=c, frequency=args.frequency, amplitude=args.amplitude)
            for c in args.current]
    if args.plot:
        plot_loops(runs, args.plot)
    dicts = [r.as_dict() for r, _ in runs]
    if args.json:
        print(_dumps(dicts[0] if len(dicts) == 1 else dicts))
    else:
        keys = ("current", "force_peak", "force_max", "emf_rms", "power_noload", "power_load_mean")
        units = ("A", "N", "N", "V", "W", "W")
        print(f"ELEMRD rig: {args.frequency:g} Hz, {args.amplitude * 1e3:g} mm, load {dicts[0]['load_resistance']}")
        print("".join(f"{k + ' [' + u + ']':>22}" for k, u in zip(keys, units)))
        for d in dicts:
            print("".join(f"{_fmt(d[k]):>22}" for k in keys))
        print("force_peak: |F| at peak velocity (QC/T 491); force_max: largest |F| in the cycle")
    return 0


def cmd_analytic(args: argparse.Namespace) -> int:
    from .analysis import analytic_report

    vehicle = load_vehicle(args.vehicle) if args.vehicle else VehicleParams()
    report = analytic_report(vehicle.car, args.damping, _road_spec(args), args.speed, modes=args.modes)
    if args.json:
        print(_dumps(report))
    else:
        for key, value in report.items():
            print(f"{key:>24}  {value if isinstance(value, list) else _fmt(value)}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    if args.nsim < 1 or args.repeats < 1 or args.nthread < 0:
        raise ParameterError("bench: accepted ranges are --nsim >= 1, --repeats >= 1, --nthread >= 0")
    result = run_bench(nsim=args.nsim, duration=args.duration, nthread=args.nthread or None,
                       repeats=args.repeats).as_dict()
    if args.json:
        print(_dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>26}  {value:.4g}" if isinstance(value, float) else f"{key:>26}  {value}")
    return 0


def _jsonable(value: Any) -> Any:
    """Plain JSON types; infinities (an open circuit) become the string "inf"."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def _dumps(value: Any) -> str:
    return json.dumps(_jsonable(value), allow_nan=False)


COMMANDS = {"run": cmd_run, "compare": cmd_compare, "rig": cmd_rig, "analytic": cmd_analytic,
            "bench": cmd_bench}


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except ParameterError as exc:
        message = str(exc)
        print(message if message.startswith("regen-mj") else f"regen-mj: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("regen-mj: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
