"""What the ``regen-mj`` commands share on the command line: option types, option groups, and
reading the options into the vehicle, road, run settings and controller.

Below the command modules of `regen_mj.cli` (and `regen_mj.cli.full_car`, `regen_mj.sweep`), which
all import it; it imports none of them, so the commands never import each other's helpers. Options
carry SI units in their help ([m/s], [s], [N s/m], [A]). Printing and writing results is
`regen_mj.cli.output`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys

from ..errors import NotFoundError
from ..params import ParameterError, VehicleParams, default_vehicle, load_vehicle
from ..validate import MAX_SEED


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
        if 0 < value < sys.float_info.min:  # subnormal: passes "> 0", overflows a division later
            raise argparse.ArgumentTypeError(
                f"{text!r} is subnormal: accepted range is 0 or at least {sys.float_info.min:.4g}"
                if not strict else f"{text!r} is subnormal: accepted range is at least "
                f"{sys.float_info.min:.4g}")
        return value

    return parse


positive = _number(strict=True)  # argparse type: a finite float > 0
nonnegative = _number(strict=False)  # argparse type: a finite float >= 0


def integer_at_least(low: int, high: int | None = None):
    """argparse type: an integer >= ``low`` (and <= ``high``, a bound of the machine)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (high is not None and value > high):
            accepted = f"an integer >= {low}" if high is None else f"an integer from {low} to {high}"
            raise argparse.ArgumentTypeError(f"{text!r}: accepted range is {accepted}")
        return value

    return parse


# Threads and processes beyond a few per core only add contention (and 10**9 of them would not
# start): the bound is stated in the message.
MAX_THREADS = 4 * (os.cpu_count() or 1)


seed = integer_at_least(0, MAX_SEED)  # int64: sweep tables and noise streams store seeds so


def add_vehicle(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", metavar="NAME|FILE",
                   help="a shipped vehicle (default: damper dynamics, bump stops, FEM generator; paper: "
                        "as printed; listed by regen-mj presets) or a TOML file with [car] / [elemrd] "
                        "overrides (default: default)")
    p.add_argument("--load", default=None,
                   help="generator load: open, matched (Ra = R0) or ohms (default: the --vehicle "
                        "file's load_resistance if it sets one, else matched)")
    p.add_argument("--generator", metavar="NAME|FILE",
                   help="a shipped generator file (listed by regen-mj presets) or one written by "
                        "generator fem --out (or its --json output): the design's FEM ke(x) and "
                        "cogging tables replace the analytic ELEMRD generator")
    add_mr_model(p)


def add_mr_model(p: argparse.ArgumentParser) -> None:
    from ..params import MR_MODELS

    p.add_argument("--mr-model", choices=MR_MODELS, default=None,
                   help="MR damper law: bingham (the paper's) or bouc-wen (hysteretic; its shape from "
                        "the vehicle file's [elemrd.bouc_wen]) (default: the --vehicle file's mr_model)")


def with_mr_model(args: argparse.Namespace, elemrd):
    """The ELEMRD with --mr-model applied (the vehicle file's law without it)."""
    model = getattr(args, "mr_model", None)
    return elemrd if model is None else dataclasses.replace(elemrd, mr_model=model)


def add_road(p: argparse.ArgumentParser, *, analytic: bool = False) -> None:
    p.add_argument("--road-class", default="C", help="ISO 8608 class A-H (default C)")
    p.add_argument("--speed", type=positive, default=20.0, help="vehicle speed [m/s] (default 20)")
    p.add_argument("--road-convention", default="iso", choices=("iso", "paper"),
                   help="road intensity: ISO 8608 one-sided PSD, or the paper's filter literally")
    p.add_argument("--road-cutoff", type=nonnegative, default=0.01,
                   help="low cutoff n1 of the filtered road [1/m] (default 0.01; 0 = white velocity)")
    if not analytic:
        p.add_argument("--road-generator", default="filtered", choices=("filtered", "spectral"),
                       help="road profile: the paper's first-order filtered white noise, or a "
                            "spectral (inverse FFT) draw of the ISO 8608 PSD (default filtered)")


def add_run(p: argparse.ArgumentParser) -> None:
    add_road(p)
    add_vehicle(p)
    p.add_argument("--damping", type=nonnegative, default=None,
                   help="passive reference damper [N s/m] (default: the vehicle's passive_damping, 1500)")
    p.add_argument("--duration", type=positive, default=60.0, help="simulated time [s] (default 60)")
    p.add_argument("--dt", type=positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    p.add_argument("--seed", type=seed, default=0, help="road seed (default 0)")
    p.add_argument("--warmup", type=nonnegative, default=None,
                   help="metrics skip the first WARMUP seconds (default 5, or half the run if shorter)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def controller_names() -> list[str]:
    from ..control import controller_names

    return controller_names()


FULL_CAR_ONLY = "full-car-lqr"  # not an entry point: it needs the whole car (regen_mj/cli/full_car.py)


# Per-law options of `run`: flag -> the controller keyword it sets (see docs/control.md).
CONTROLLER_OPTIONS = {
    "--q1": ("q1", positive, "LQR weight on sprung-mass acceleration"),
    "--q2": ("q2", positive, "LQR weight on suspension deflection"),
    "--q3": ("q3", nonnegative, "LQR weight on tire deflection"),
    "--kp": ("kp", nonnegative, "PID proportional gain on body velocity [N s/m]"),
    "--ki": ("ki", nonnegative, "PID gain on the leaky integral of body velocity [N/m]"),
    "--kd": ("kd", nonnegative, "PID gain on body acceleration [kg], < ms"),
    "--tau-i": ("tau_i", positive, "PID integral leak time constant [s]"),
    "--c-sky": ("c_sky", nonnegative, "skyhook / hybrid sky damping [N s/m]"),
    "--c-ground": ("c_ground", nonnegative, "groundhook / hybrid ground damping [N s/m]"),
    "--c-min": ("c_min", nonnegative, "add / sh-add low damping [N s/m]"),
    "--c-max": ("c_max", nonnegative, "add / sh-add high damping [N s/m]"),
    "--alpha": ("alpha", positive, "sh-add skyhook/ADD crossover frequency [rad/s]"),
    "--horizon": ("horizon", nonnegative, "lqr-preview road preview [s]"),
    "--preview-step": ("preview_step", positive, "lqr-preview spacing of the preview points [s]"),
    "--accel-noise": ("accel_noise", positive, "lqr-kalman: accelerometer noise the filter assumes [m/s^2]"),
    "--deflection-noise": ("deflection_noise", positive, "lqr-kalman: deflection noise the filter assumes [m]"),
    "--road-intensity": ("road_intensity", positive, "lqr-kalman: road velocity intensity the filter assumes [m^2/s]"),
}


def add_controller_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--weights", metavar="NAME|FILE",
                   help="controller weights: a shipped preset (lqr-tuned, pid-tuned, ...; listed by "
                        "regen-mj presets) or a TOML file as tune writes (docs/control.md)")
    for flag, (dest, kind, text) in CONTROLLER_OPTIONS.items():
        p.add_argument(flag, dest=dest, type=kind, default=None, help=text)
    p.add_argument("--active", action="store_true",
                   help="apply the law's desired force with an ideal actuator (no ELEMRD, no clipping)")
    from ..sensors import add_sensor_options

    add_sensor_options(p)


# -- the full car's run options (regen_mj/cli/full_car.py runs them) -------------------------
MODELS = ("quarter_car", "full_car")


def add_model_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", default="quarter_car", choices=MODELS,
                   help="quarter_car (default) or full_car (7 DOF, four ELEMRDs; --vehicle then takes "
                        "[body], [corner.front], [corner.rear], [elemrd])")


def add_run_options(p: argparse.ArgumentParser) -> None:
    """``run`` options of the full car (ignored by the quarter car)."""
    add_model_option(p)
    p.add_argument("--track-coherence", default=None, choices=("iso", "none", "full"),
                   help="full_car: left/right road coherence (iso: Loehe-Zehelein; none: independent; "
                        "full: identical tracks) (default iso)")
    p.add_argument("--scenario", default=None, choices=("iso", "roll-bump", "pitch-step"),
                   help="full_car: random ISO road, a bump under the left track, or a step under both "
                        "tracks (default iso)")


def add_rollout_options(p: argparse.ArgumentParser) -> None:
    """What `run` and `view` share: the controller and its options, road, vehicle, run settings,
    and the full car's --model / --track-coherence / --scenario."""
    p.add_argument("--controller", default=None,
                   help=f"{', '.join(controller_names())}, or {FULL_CAR_ONLY} with --model full_car "
                        "(default: the --weights file's, else passive)")
    p.add_argument("--current", type=nonnegative, default=None,
                   help="constant-current: ELEMRD coil current [A] (default 0)")
    p.add_argument("--engine", choices=("native", "python"), default=None,
                   help="native (the law runs in the MuJoCo plugin, one mujoco.rollout call) or "
                        "python (numpy between steps); both give the same metrics (docs/native.md). "
                        "Default: native for every shipped law, python for an --active one or "
                        "full-car-lqr")
    add_controller_options(p)
    add_run(p)
    add_run_options(p)  # the full car's --model, --track-coherence, --scenario


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """--quiet on every command (and generator sub-command): no progress on stderr."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command in action.choices.values():
                if not any(isinstance(a, argparse._SubParsersAction) for a in command._actions):
                    command.add_argument("--quiet", "-q", action="store_true",
                                         help="no progress bar or progress lines on stderr")
                add_quiet(command)


def vehicle_file(args: argparse.Namespace) -> VehicleParams:
    """--vehicle (a shipped name or a file), else the default vehicle; a car whose static loads,
    deflections or modes are not finite numbers > 0 is refused (`regen_mj.stability.check_car`):
    what every quarter-car command reads."""
    from ..stability import check_vehicle

    vehicle = load_vehicle(args.vehicle) if getattr(args, "vehicle", None) else default_vehicle()
    check_vehicle(vehicle)
    return vehicle


def vehicle_of(args: argparse.Namespace) -> VehicleParams:
    vehicle = vehicle_file(args)
    elemrd = elemrd_for_load(args, vehicle, "matched")
    if getattr(args, "generator", None):
        from ..files import check_input_file
        from ..generator.tables import load_generator
        from ..presets import resolve

        check_input_file(resolve("generator", args.generator), "--generator")
        elemrd = dataclasses.replace(elemrd, generator=load_generator(args.generator))
    return VehicleParams(car=vehicle.car, elemrd=with_mr_model(args, elemrd))


def elemrd_for_load(args: argparse.Namespace, vehicle: VehicleParams, default: str):
    """The ELEMRD with --load applied; without --load, the file's load_resistance, else ``default``."""
    from ..params import elemrd_params_for_load

    if args.load is not None:
        return elemrd_params_for_load(args.load, vehicle.elemrd)
    if args.vehicle:  # already read and validated by load_vehicle
        from ..params import vehicle_table

        table = vehicle_table(args.vehicle).get("elemrd", {})  # with its base vehicle's keys
        if "load_resistance" in table:
            return vehicle.elemrd
    return elemrd_params_for_load(default, vehicle.elemrd)


def road_spec(args: argparse.Namespace):
    from ..road import RoadSpec

    return RoadSpec(
        road_class=args.road_class,
        generator=getattr(args, "road_generator", "filtered"),
        convention=args.road_convention,
        cutoff_spatial_frequency=args.road_cutoff,
    )


def run_config(args: argparse.Namespace, vehicle: VehicleParams):
    from ..model import check_timestep
    from ..rollout import RunConfig

    config = RunConfig(
        speed=args.speed, duration=args.duration, dt=args.dt, warmup=args.warmup, seed=args.seed,
        road=road_spec(args),
    )
    check_timestep(config.dt, vehicle)
    from ..limits import check_rollout

    check_rollout(config.duration, config.dt, nsim=max(len(getattr(args, "currents", None) or [1]), 1),
                  speed=config.speed)
    return config


def check_current(current: float | None, vehicle: VehicleParams) -> None:
    limit = vehicle.elemrd.max_current
    if current is not None and not (0 <= current <= limit):
        raise ParameterError(f"current = {current!r} A: accepted range is 0 to {limit} A (the MR limit)")


def damping_of(args: argparse.Namespace, vehicle: VehicleParams) -> float:
    """--damping [N s/m] if given, else the vehicle's reference passive damping."""
    damping = getattr(args, "damping", None)
    return vehicle.car.passive_damping if damping is None else damping


def controller_of(args: argparse.Namespace, vehicle: VehicleParams):
    """The controller `run` asks for: --controller, its --weights file, then per-law options."""
    import inspect
    from importlib import metadata

    from ..control import ENTRY_POINT_GROUP, make_controller

    name, params = args.controller, {}
    if args.weights:
        from regen_mj.controllers.weights import read_weights

        file_name, params = read_weights(args.weights)
        if name is not None and name != file_name:
            raise ParameterError(
                f"--weights {args.weights!r} holds {file_name!r} weights; accepted with "
                f"--controller {file_name} (or without --controller)")
        name = file_name
    if name is None:  # --controller '' is an error below, not passive
        name = "passive"
    if name == FULL_CAR_ONLY:
        raise ParameterError(f"--controller {FULL_CAR_ONLY} needs the full car: add --model full_car")
    if name not in controller_names():
        raise NotFoundError("--controller", name, [*controller_names(), f"{FULL_CAR_ONLY} (--model full_car)"])
    for dest, _, _ in CONTROLLER_OPTIONS.values():
        if getattr(args, dest) is not None:
            params[dest] = getattr(args, dest)
    if args.active:
        params["active"] = True
    factory = next(ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.name == name).load()
    accepted = {k for k, p in inspect.signature(factory).parameters.items()
                if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
    if args.current is not None and name != "constant-current":
        raise ParameterError(f"--current applies to --controller constant-current, not {name!r}")
    # Options that do not apply are refused, not ignored (the full car passes its axle's damping
    # and says in damping_given whether the user gave --damping).
    if name != "passive" and getattr(args, "damping_given", getattr(args, "damping", None) is not None):
        raise ParameterError(f"--damping applies to --controller passive (the reference damper), not {name!r}")
    if name == "passive":
        params.setdefault("damping", damping_of(args, vehicle))
    elif name == "constant-current":
        params.setdefault("current", args.current if args.current is not None else 0.0)
        params.setdefault("max_current", vehicle.elemrd.max_current)
    if "vehicle" in accepted:
        params["vehicle"] = vehicle
    unknown = sorted(set(params) - accepted)
    if unknown:
        flags = {dest: flag for flag, (dest, _, _) in CONTROLLER_OPTIONS.items()}
        flags.update(active="--active", damping="--damping", current="--current")
        takes = sorted(flags.get(k, k) for k in accepted - {"vehicle", "max_current", "saturate"})
        raise ParameterError(
            f"controller {name!r} does not take {', '.join(flags.get(k, k) for k in unknown)}; "
            f"it takes {', '.join(takes) or 'no options'}")
    controller = make_controller(name, **params)
    refuse_unused_elemrd(args, controller)
    from ..sensors import apply_sensor_options

    return apply_sensor_options(args, controller)


def refuse_unused_elemrd(args: argparse.Namespace, controller=None) -> None:
    """A controller whose output is a force (passive, --active) runs no ELEMRD: its --load,
    --generator and a user vehicle file's [elemrd] table would be ignored, so they are refused.
    (Shipped vehicles describe whole cars and are exempt.) Without ``controller`` (before
    anything is loaded), the check uses --controller / --active alone."""
    if controller is None:
        if getattr(args, "weights", None) or not (
                (getattr(args, "controller", None) or "passive") == "passive" or getattr(args, "active", False)):
            return
        name = getattr(args, "controller", None) or "passive"
    elif getattr(controller, "output", "current") != "force":
        return
    else:
        name = controller.describe()["controller"]
    for flag in ("load", "generator", "mr_model"):
        if getattr(args, flag, None) is not None:
            if flag == "load":  # a bad value is reported as such first
                from ..params import elemrd_params_for_load

                elemrd_params_for_load(args.load)
            raise ParameterError(f"--{flag.replace('_', '-')} applies to controllers that drive the ELEMRD; {name!r} "
                                 "applies an ideal force (no ELEMRD, no generator)")
    vehicle = getattr(args, "vehicle", None)
    from ..presets import is_name

    if vehicle and not is_name(vehicle) and "elemrd" in vehicle_tables(vehicle):
        raise ParameterError(f"--vehicle {vehicle!r} sets [elemrd], which {name!r} does not use (an "
                             "ideal force, no ELEMRD): remove the table or choose an ELEMRD controller")


def vehicle_tables(path: str) -> dict:
    from ..params import read_toml

    return read_toml(path)


def add_outputs(p: argparse.ArgumentParser) -> None:
    p.add_argument("--html", metavar="FILE",
                   help="write a self-contained meshcat replay of the run (.html, opens offline)")
    p.add_argument("--mcap", metavar="FILE",
                   help="log every signal at full rate, poses and the scene to an MCAP file (Foxglove)")
    add_force(p)


def add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true",
                   help="overwrite existing outputs (without it, an existing output is an error)")


def native_runner(args: argparse.Namespace, controller, config, vehicle: VehicleParams):
    """The native runner ``sink -> Rollout`` for --engine native (or by default where the
    controller has a native law), None for the numpy engine."""
    from .. import native
    from ..engine import choose

    # The one choice of regen_mj.engine: the plugin for every controller of the coil current (its
    # law inside it, or Python writing ctrl); --engine native with an ideal force law is refused
    # here, before any output is created.
    if choose(controller, args.engine) == "python":
        return None
    return lambda sink: native.run(controller, config, vehicle, record=False, sink=sink)


def add_run_command(sub) -> argparse.ArgumentParser:
    """``regen-mj run`` on the sub-parsers ``sub``: the rollout options and the --html / --mcap outputs."""
    run = sub.add_parser("run", help="one rollout on an ISO 8608 road; prints the metrics")
    add_rollout_options(run)
    add_outputs(run)
    return run
