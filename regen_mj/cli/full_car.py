"""The full car on the command line: ``regen-mj run|analytic --model full_car``.

Kept apart from the command modules (which only call the hooks here) so that the quarter-car
commands are untouched: the options added are ``--model``, ``--track-coherence`` and ``--scenario``
(declared with the other shared options in `regen_mj.cli.options`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tomllib
from typing import Any

from ..params import ParameterError


def is_full_car(args: argparse.Namespace) -> bool:
    return getattr(args, "model", "quarter_car") == "full_car"


def refuse_full_car_options(args: argparse.Namespace) -> None:
    """The quarter car has one track and the ISO road only: say so rather than ignore the option."""
    for flag in ("track_coherence", "scenario"):
        if getattr(args, flag, None) is not None:
            raise ParameterError(f"--{flag.replace('_', '-')}: accepted with --model full_car only")


def _file_sets(path: str | None, table_path: tuple[str, ...], key: str) -> bool:
    if not path:
        return False
    from ..presets import resolve

    table: Any = tomllib.loads(resolve("vehicle", path).read_text())
    for name in table_path:
        table = table.get(name, {}) if isinstance(table, dict) else {}
    return isinstance(table, dict) and key in table


def full_car_file(args: argparse.Namespace):
    """FullCarParams of --vehicle (a shipped name or a file), else the default full car; a car
    whose static loads, deflections or modes are not finite numbers > 0 is refused
    (`regen_mj.full_car.check_full_car`)."""
    from ..full_car import check_full_car, default_full_car, load_full_car

    params = load_full_car(args.vehicle) if getattr(args, "vehicle", None) else default_full_car()
    check_full_car(params)
    return params


def full_car_params(args: argparse.Namespace):
    """FullCarParams from --vehicle (if any), with --load and --damping applied like the quarter car's:
    an option given on the command line wins over the file, the file over the defaults."""
    from ..params import elemrd_params_for_load

    params = full_car_file(args)
    load = getattr(args, "load", None)
    if load is not None:
        params = dataclasses.replace(params, elemrd=elemrd_params_for_load(load, params.elemrd))
    elif not _file_sets(args.vehicle, ("elemrd",), "load_resistance"):
        params = dataclasses.replace(params, elemrd=elemrd_params_for_load("matched", params.elemrd))
    from .options import with_mr_model

    params = dataclasses.replace(params, elemrd=with_mr_model(args, params.elemrd))  # --mr-model
    damping = getattr(args, "damping", None)
    if damping is not None:  # given on the command line: it wins over the file, on both axles
        for axle in ("front", "rear"):
            corner = dataclasses.replace(getattr(params, axle), passive_damping=float(damping))
            params = dataclasses.replace(params, **{axle: corner})
    return params


def full_car_controller(args: argparse.Namespace, params):
    """--controller for the full car: full-car-lqr, or any quarter-car law once per axle."""
    from . import options as cli_options
    from ..full_car_rollout import AxleControllers

    if args.controller == "full-car-lqr":
        from regen_mj.controllers.full_car_lqr import PAPER_WEIGHTS, FullCarLQR

        unsupported = [flag for flag, (dest, _, _) in cli_options.CONTROLLER_OPTIONS.items()
                       if dest not in ("q1", "q2", "q3") and getattr(args, dest, None) is not None]
        if getattr(args, "current", None) is not None:
            unsupported.append("--current")
        from ..sensors import sensor_spec

        if sensor_spec(args) is not None:  # the sensors wrap quarter-car laws only
            unsupported.append("--sensor-*")
        if unsupported or getattr(args, "weights", None):
            raise ParameterError(f"controller 'full-car-lqr' takes --q1, --q2, --q3 and --active; got "
                                 f"{', '.join(unsupported + (['--weights'] if args.weights else []))}")
        weights = {k: (getattr(args, k) if getattr(args, k) is not None else v) for k, v in PAPER_WEIGHTS.items()}
        return FullCarLQR(params, active=bool(args.active), **weights)
    parts = []
    for axle in ("front", "rear"):
        vehicle = params.quarter_car(axle)
        axle_args = argparse.Namespace(**{**vars(args), "damping": getattr(params, axle).passive_damping,
                                          "damping_given": getattr(args, "damping", None) is not None})
        parts.append(cli_options.controller_of(axle_args, vehicle))
    return AxleControllers(*parts)


def prepare_run(args: argparse.Namespace):
    """(args with the full car's defaults filled, params, config, controller, runner(sink)) for
    ``run`` and ``view --model full_car``; everything checked before anything runs."""
    from . import options as cli_options
    from ..full_car import check_timestep
    from ..full_car_rollout import run_full_car
    from ..rollout import RunConfig

    if getattr(args, "generator", None):
        raise ParameterError("--generator: accepted only with the quarter car (not --model full_car)")
    params = full_car_params(args)
    args = argparse.Namespace(**{**vars(args), "track_coherence": args.track_coherence or "iso",
                                 "scenario": args.scenario or "iso"})
    config = RunConfig(speed=args.speed, duration=args.duration, dt=args.dt, warmup=args.warmup,
                       seed=args.seed, road=cli_options.road_spec(args))
    check_timestep(config.dt, params)
    from ..limits import check_rollout

    check_rollout(config.duration, config.dt, nroads=8, what="the full-car run", speed=config.speed)  # 4 corners, 2 tracks
    limit = params.elemrd.max_current
    if args.current is not None and not (0 <= args.current <= limit):
        raise ParameterError(f"current = {args.current!r} A: accepted range is 0 to {limit} A (the MR limit)")
    controller = full_car_controller(args, params)

    from .. import native
    from ..engine import choose

    # --engine: native by default where every strut's law has one (docs/native.md), else python.
    engine = choose(controller, getattr(args, "engine", None))
    run = native.run_full_car if engine == "native" else run_full_car

    def runner(sink):
        return run(controller, config, params, coherence=args.track_coherence,
                   scenario=args.scenario, record=False, sink=sink)

    return args, params, config, controller, runner


def cmd_run(args: argparse.Namespace) -> int:
    """``regen-mj run --model full_car``."""
    from . import output as cli_output
    from ..full_car import CORNERS

    args, params, config, controller, runner = prepare_run(args)
    # --html / --mcap: the quarter car's sinks (the scene comes from the compiled model, the
    # MCAP signals are the engine's <signal>_<corner> names); docs/viewer.md, docs/logging.md.
    result = cli_output.run_with_outputs(args, controller, config, params, runner=runner)
    summary = result.summary()
    summary.update(model="full_car", track_coherence=args.track_coherence, scenario=args.scenario,
                   vehicle=dataclasses.asdict(params))
    for corner in CORNERS:
        cli_output.warn_regime({k[:-len(corner) - 1]: v for k, v in summary.items() if k.endswith(f"_fraction_{corner}")},
                        label=f"corner {corner}", bump_stop=params.corner(corner).bump_stop)
    if args.json:
        print(cli_output.dumps(summary))
        return 0
    load = params.elemrd.load_resistance
    road = (f"ISO 8608 class {config.road.road_class} road ({args.track_coherence} track coherence)"
            if args.scenario == "iso" else f"{args.scenario} road")
    print(f"full car, {road}, {config.speed:g} m/s, {config.duration:g} s at dt = {config.dt:g} s, seed "
          f"{config.seed}; RMS over t >= {config.warmup:g} s{cli_output.warmup_note(config)}; generator load "
          f"{'open' if math.isinf(load) else f'{load:g} ohm'}; controller {controller.describe()['controller']}")
    for key, unit in (("heave_acc_rms", "m/s^2"), ("heave_acc_wk_rms", "m/s^2"), ("heave_vdv", "m/s^1.75"),
                      ("pitch_acc_rms", "rad/s^2"), ("roll_acc_rms", "rad/s^2"),
                      ("pitch_peak", "rad"), ("roll_peak", "rad"), ("power_dissipated_mean", "W"),
                      ("power_load_mean", "W")):
        print(f"{key + ' [' + unit + ']':<32}{cli_output.fmt(summary[key]):>12}")
    print(f"{'':<32}" + "".join(f"{c:>12}" for c in CORNERS))
    for key, unit in (("sma_rms", "m/s^2"), ("sma_wk_rms", "m/s^2"), ("vdv", "m/s^1.75"), ("sws_rms", "m"), ("sws_peak", "m"), ("dtl_rms", "N"),
                      ("power_dissipated_mean", "W"), ("power_load_mean", "W"),
                      ("sws_over_limit_fraction", "-"), ("lift_off_fraction", "-"),
                      ("actuator_saturation_fraction", "-")):
        print(f"{key + ' [' + unit + ']':<32}" + "".join(f"{cli_output.fmt(summary[f'{key}_{c}']):>12}" for c in CORNERS))
    return 0


def cmd_analytic(args: argparse.Namespace) -> int:
    """``regen-mj analytic --model full_car [--modes]``: the 7-DOF modes (theory and MuJoCo)."""
    from . import output as cli_output
    from ..full_car import modes_report

    params = full_car_file(args)
    report = modes_report(params)
    report["static_tire_load"] = params.static_tire_load.tolist()
    report["static_suspension_deflection"] = params.static_suspension_deflection.tolist()
    if args.json:
        print(cli_output.dumps(report))
    else:
        cli_output.print_report(report)
    return 0
