"""The ``regen-mj`` command line (`build_parser` lists the commands, `main` runs one).

Bad input exits with status 2 and one line on stderr naming the value and the accepted range;
nothing is written before the input has been checked. Each `regen_mj.errors` class has its own
exit status (`EXIT_STATUSES`, printed by ``regen-mj --help``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import sys
from pathlib import Path
from typing import Sequence

from . import interrupts
from .errors import OutputError, RegenMjError
from .params import ParameterError
from .cli_options import (  # noqa: F401  (re-exported: the old names regen_mj.cli.<name> stay valid)
    add_controller_options as _add_controller_options, add_run_command, add_force as _add_force, add_mr_model as _add_mr_model,
    add_outputs as _add_outputs, add_quiet as _add_quiet, add_road as _add_road,
    add_rollout_options as _add_rollout_options, add_run as _add_run, add_vehicle as _add_vehicle,
    check_current as _check_current, controller_names as _controller_names, controller_of as _controller,
    CONTROLLER_OPTIONS, damping_of, elemrd_for_load as _elemrd_for_load, FULL_CAR_ONLY, integer_at_least,
    MAX_THREADS as _MAX_THREADS, native_runner as _engine, nonnegative as _nonnegative, positive as _positive,
    refuse_unused_elemrd as _refuse_unused_elemrd, road_spec as _road_spec, run_config as _run_config,
    seed as _seed, vehicle_file as _vehicle_file, vehicle_of as _vehicle, vehicle_tables as _vehicle_tables, with_mr_model as _with_mr_model,
)
from .cli_output import (  # noqa: F401  (re-exported: the old names regen_mj.cli.<name> stay valid)
    describe_run as _describe_run, dumps as _dumps, fmt as _fmt, print_report, REPORT_UNITS, ROWS,
    run_with_outputs as _run_with_outputs, table as _table, warmup_note, warn_regime, with_unit as _with_unit,
)

DESCRIPTION = ("regen-mj: vehicle suspensions with an electromagnetic energy-regenerative MR damper "
               "(ELEMRD) in MuJoCo; reproduces Wei et al., World Electric Vehicle Journal 2025.")
# What `main` exits with (regen_mj/errors.py): documented in --help and the README.
EXIT_STATUSES = (
    (0, "success"),
    (2, "bad input: a value out of range, a malformed file, or a name that does not exist"),
    (3, "the simulation failed (divergence, a regime the model cannot represent)"),
    (4, "a file or folder could not be read or written"),
    (5, "a helper process (meshcat server, worker pool) failed"),
    (130, "interrupted (Ctrl-C)"),
)
EPILOG = ("--vehicle, --weights and --generator take a shipped name (listed by regen-mj presets) or a "
          "path.\n\nexit status:\n" + "\n".join(f"  {code:>3}  {text}" for code, text in EXIT_STATUSES))


from .argparsing import Parser as _Parser  # noqa: E402 - usage errors: one line, exit 2 (regen_mj/argparsing.py)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="regen-mj", description=DESCRIPTION, epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, title="commands",
                                metavar="COMMAND")

    add_run_command(sub)  # regen_mj/cli_options.py: the sweep builds the same parser

    _add_replay_parsers(sub)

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
    rig.add_argument("--vehicle", metavar="NAME|FILE",
                     help="a shipped vehicle (listed by regen-mj presets) or a TOML file with [elemrd] overrides")
    rig.add_argument("--json", action="store_true", help="print one JSON object (a list for several currents)")
    rig.add_argument("--plot", metavar="FILE", help="write force-displacement/velocity loops (PNG, SVG, PDF)")
    _add_mr_model(rig)
    _add_force(rig)

    analytic = sub.add_parser("analytic", help="exact stationary RMS of the linear passive car (Lyapunov)")
    _add_road(analytic, analytic=True)
    analytic.add_argument("--damping", type=_nonnegative, default=None,
                          help="[N s/m] (default: the vehicle's passive_damping, 1500)")
    analytic.add_argument("--vehicle", metavar="NAME|FILE",
                          help="a shipped vehicle (listed by regen-mj presets) or a TOML file with [car] overrides")
    analytic.add_argument("--modes", action="store_true", help="also print the natural frequencies")
    analytic.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    from .full_car_cli import add_model_option as _add_full_car_model_option

    _add_full_car_model_option(analytic)  # --model full_car: the seven modes

    bench = sub.add_parser("bench", help="closed-loop Batch throughput against bare mujoco.rollout")
    bench.add_argument("--nsim", type=int, nargs="+", default=[64, 1024],
                       help="batch sizes, each timed (default 64 1024)")
    bench.add_argument("--duration", type=_positive, default=2.0, help="simulated time [s] (default 2)")
    bench.add_argument("--nthread", type=int, default=0, help="threads (default: all cores)")
    bench.add_argument("--repeats", type=int, default=3,
                       help="timed repetitions of each path, interleaved; the best of each counts (default 3)")
    bench.add_argument("--controller", nargs="+", default=["lqr-paper", "skyhook"],
                       help="laws in the closed loop, each timed at each --nsim (registered names with a "
                            "native law; default lqr-paper skyhook)")
    bench.add_argument("--single-controller", default="lqr-paper",
                       help="native: the law of the one-run timing against raw mj_step (default lqr-paper)")
    bench.add_argument("--task-steps", type=int, default=400,
                       help="native: agent steps of the dm-control task timing (0: none; default 400)")
    bench.add_argument("--engine", choices=("native", "python"), default="native",
                       help="native: the plugin closed loop (and one run against raw mj_step); python: "
                            "numpy between Batch.step() calls (default native)")
    bench.add_argument("--single-duration", type=_positive, default=60.0,
                       help="native: simulated time of the one-run timing against raw mj_step [s] (default 60)")
    bench.add_argument("--json", action="store_true",
                       help="print one JSON object (throughputs in simulation-steps per second, ratios)")
    _add_study_parsers(sub)
    _add_response_parser(sub)
    _add_leaderboard_parser(sub)
    from .episode_cli import add_parser as _add_episode_parser  # light: dm_control loads on use

    _add_episode_parser(sub)
    from .generator.cli import add_parsers as _add_generator_parsers  # light: gmsh loads on use

    _add_generator_parsers(sub)
    from .sweep import add_parser as _add_sweep_parser  # light: numpy and Dask load on use

    _add_sweep_parser(sub)
    presets = sub.add_parser("presets", help="list the shipped vehicle, weights and generator files by name")
    presets.add_argument("--json", action="store_true", help="print one JSON object (name, description, path)")
    _add_quiet(parser)
    return parser


# -- shared helpers: regen_mj/cli_options.py (options), regen_mj/cli_output.py (printing) -------


# -- replays and logs (regen_mj/viz, regen_mj/mcaplog.py; docs/viewer.md, docs/logging.md) -------


def _add_replay_parsers(sub) -> None:
    log = sub.add_parser("log", help="summarise an MCAP log written by run --mcap (checks that it reads)")
    log.add_argument("file", metavar="FILE", help="an MCAP file written by run --mcap (or its .partial)")
    log.add_argument("--json", action="store_true", help="print one JSON object")
    view = sub.add_parser("view", help="run, then serve the meshcat replay on 127.0.0.1 (Ctrl-C ends it)")
    _add_rollout_options(view)


def cmd_log(args: argparse.Namespace) -> int:
    from .mcaplog import scan_log

    log = scan_log(args.file)  # chunk by chunk: memory independent of the file's size
    n = log.steps
    out = {
        "file": args.file, "complete": log.complete, "interrupted": log.interrupted, "steps": n,
        "start_s": log.start_s, "end_s": log.end_s,
        "signals": log.signals, "transforms": log.transforms, "metrics": log.metrics,
    }
    if args.json:
        print(_dumps(out))
    else:
        state = ("complete" if log.complete and not log.interrupted else
                 "interrupted (kept up to its last step)" if log.interrupted else
                 "cut short (read up to its last complete chunk)")
        span = f"t = {out['start_s']:g} to {out['end_s']:g} s"
        print(f"{args.file}: {state}; {n} steps, {span}; {len(log.signals)} signals; "
              f"{log.transforms} /tf messages")
        for key, value in log.metrics.items():
            print(f"{key:>26}  {_fmt(value)}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    import time

    from .rollout import run
    from .viz.viewer import Replay, serve

    from .full_car_cli import is_full_car, prepare_run, refuse_full_car_options

    replay = Replay()
    if is_full_car(args):
        args, _, config, controller, runner = prepare_run(args)
        result = runner(replay)
        header = (f"full car, {args.scenario} road, {config.speed:g} m/s, {config.duration:g} s; "
                  f"controller {controller.describe()['controller']}")
    else:
        refuse_full_car_options(args)
        _refuse_unused_elemrd(args)
        vehicle = _vehicle(args)
        config = _run_config(args, vehicle)
        _check_current(args.current, vehicle)
        controller = _controller(args, vehicle)
        engine = _engine(args, controller, config, vehicle)
        result = engine(replay) if engine else run(controller, config, vehicle, record=False, sink=replay)
        header = _describe_run(config, vehicle) + "\n" + _table([(controller.describe()["controller"],
                                                                  result.summary())])
    summary = result.summary()
    with serve(replay.commands()) as server:
        if args.json:
            print(_dumps({"url": server.web_url, **summary}), flush=True)
        else:
            print(header)
            print(f"meshcat replay: {server.web_url}  (served on 127.0.0.1 only; Ctrl-C ends it)", flush=True)
        while server.process.poll() is None:
            time.sleep(0.2)
        from .errors import ServiceError

        raise ServiceError(f"meshcat server exited with status {server.process.returncode}")


# -- commands -------------------------------------------------------------------------------------


def cmd_run(args: argparse.Namespace) -> int:
    from .full_car_cli import is_full_car

    if is_full_car(args):
        from .full_car_cli import cmd_run as cmd_run_full_car

        return cmd_run_full_car(args)
    from .full_car_cli import refuse_full_car_options

    refuse_full_car_options(args)
    _refuse_unused_elemrd(args)

    vehicle = _vehicle(args)
    config = _run_config(args, vehicle)
    _check_current(args.current, vehicle)
    controller = _controller(args, vehicle)
    result = _run_with_outputs(args, controller, config, vehicle, runner=_engine(args, controller, config, vehicle))
    summary = result.summary()
    summary["vehicle"] = dataclasses.asdict(vehicle)
    warn_regime(summary, bump_stop=vehicle.car.bump_stop)
    if args.json:
        print(_dumps(summary))
    else:
        name = controller.describe()["controller"]
        print(_describe_run(config, vehicle))
        print(_table([(name, summary)]))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    import numpy as np

    from . import native
    from .analysis import analytic_report
    from .control import make_controller

    # The engine `run` uses by default (native: every law here has one), so that the columns equal
    # `run` bit for bit.
    run, run_batch = native.run, native.run_batch
    vehicle = _vehicle(args)
    config = _run_config(args, vehicle)
    for current in args.currents:
        _check_current(current, vehicle)
    damping = damping_of(args, vehicle)
    passive = run(make_controller("passive", damping=damping), config, vehicle, record=False)
    elemrd = run_batch(
        make_controller("constant-current", current=np.array(args.currents),
                        max_current=vehicle.elemrd.max_current),
        config, vehicle, seeds=[config.seed] * len(args.currents),
    )
    columns = [(f"passive {damping:g}", passive.summary())]
    try:
        exact = analytic_report(vehicle.car, damping, config.road, config.speed)
        columns.insert(0, ("exact passive", {k: exact[k] for k in ("sma_rms", "dtl_rms", "sws_rms",
                                                                   "power_dissipated_mean")}))
    except ParameterError:
        exact = None  # e.g. zero damping has no stationary state
    for i, current in enumerate(args.currents):
        columns.append((f"ELEMRD {current:g} A", elemrd.summary(i)))
    for name, column in columns[1 if exact is not None else 0:]:
        warn_regime(column, label=name, bump_stop=vehicle.car.bump_stop)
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

    vehicle = _vehicle_file(args)  # refused if degenerate, as for run (regen_mj.stability.check_car)
    params = _with_mr_model(args, _elemrd_for_load(args, vehicle, "open"))
    for current in args.current:
        _check_current(current, vehicle)
    if args.plot:
        from .files import check_output_file

        check_output_file(args.plot, "--plot", (".png", ".svg", ".pdf"), force=args.force)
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
    from .full_car_cli import is_full_car

    if is_full_car(args):
        from .full_car_cli import cmd_analytic as cmd_analytic_full_car

        return cmd_analytic_full_car(args)
    from .analysis import analytic_report

    vehicle = _vehicle_file(args)  # refused if degenerate, as for run (regen_mj.stability.check_car)
    report = analytic_report(vehicle.car, damping_of(args, vehicle), _road_spec(args), args.speed,
                             modes=args.modes)
    from .analysis import stationary_wk_rms

    # ISO 2631-1 Wk-weighted SMA RMS [m/s^2], by the frequency-domain integral (docs/comfort.md)
    report["sma_wk_rms"] = stationary_wk_rms(vehicle.car, damping_of(args, vehicle), _road_spec(args), args.speed)
    if args.json:
        print(_dumps(report))
    else:
        print_report(report)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import cmd_bench as bench_command  # regen_mj/bench.py: checks, timings, output

    return bench_command(args, max_threads=_MAX_THREADS, dumps=_dumps)


# -- tune and reproduce (regen_mj/tune.py, regen_mj/reproduce.py) ---------------------------------
def _add_study_parsers(sub) -> None:
    tunable = ("lqr", "pid", "constant-current", "passive", "add", "sh-add", "lqr-preview",
               "lqr-kalman")  # regen_mj.tune.TUNABLE (it loads MuJoCo)
    tune = sub.add_parser("tune", help="NSGA-II tuning of a controller on the paper's problem (pymoo)")
    tune.add_argument("controller", choices=tunable, help="what to tune (lqr: q1, q2, q3; pid: kp, ki, kd)")
    tune.add_argument("--pop", type=integer_at_least(4), default=64, help="population size (default 64)")
    tune.add_argument("--gens", type=integer_at_least(1), default=50, help="generations (default 50)")
    tune.add_argument("--roads", type=integer_at_least(1), default=1,
                      help="common random roads per candidate, seeds SEED, SEED+1, ... (default 1)")
    tune.add_argument("--nthread", type=integer_at_least(0, _MAX_THREADS), default=0,
                      help="Batch threads (default: all cores)")
    tune.add_argument("--workers", type=integer_at_least(1, _MAX_THREADS), default=1,
                      help="split each generation's batch over N processes (same results; default 1)")
    tune.add_argument("--dask", metavar="ADDRESS", default=None,
                      help="split each generation over a Dask cluster: local:N or tcp://HOST:PORT (docs/sweep.md)")
    tune.add_argument("--out", metavar="DIR", default=None, help="output folder (default tune-CONTROLLER)")
    _add_force(tune)
    _add_road(tune)
    _add_vehicle(tune)
    tune.add_argument("--duration", type=_positive, default=30.0, help="road length in time [s] (default 30)")
    tune.add_argument("--dt", type=_positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    tune.add_argument("--seed", type=_seed, default=0, help="pymoo seed and first road seed (default 0)")
    tune.add_argument("--warmup", type=_nonnegative, default=None,
                      help="metrics skip the first WARMUP seconds (default 5, or half the run if shorter)")
    tune.add_argument("--comfort", choices=("unweighted", "wk"), default="unweighted",
                      help="comfort objective: unweighted SMA RMS (the paper's), or wk: the ISO 2631-1 "
                           "Wk-weighted RMS sma_wk_rms (objective, passive constraint and psi)")
    tune.add_argument("--engine", choices=("native", "python"), default=None,
                      help="simulation engine (default: native where the law has a native form)")
    tune.add_argument("--json", action="store_true", help="print the summary as one JSON object")

    rep = sub.add_parser("reproduce", help="the paper's section 5 study: Table 8, Figs 11-13 and 19-25, report.md")
    rep.add_argument("--quick", action="store_true", help="short runs and a tiny tuning (about a minute)")
    rep.add_argument("--out", metavar="DIR", default="results", help="output folder (default results)")
    _add_force(rep)
    rep.add_argument("--tune", action="store_true",
                     help="re-tune LQR and PID (paper size) instead of using the shipped lqr-tuned and pid-tuned presets")
    rep.add_argument("--seed", type=_seed, default=0, help="first road seed (default 0)")
    rep.add_argument("--reference", metavar="FILE", default=None,
                     help="your own copy of the paper's numbers, same format (default: the packaged "
                          "regen_mj/data/wei2025.toml)")
    rep.add_argument("--nthread", type=integer_at_least(0, _MAX_THREADS), default=0,
                     help="Batch threads (default: all cores)")


def _out_dir(args: argparse.Namespace, text: str, *, command: str, marker) -> Path:
    from .files import check_output_dir

    return check_output_dir(text, "--out", command=command, marker=marker,
                            force=getattr(args, "force", False))


def cmd_tune(args: argparse.Namespace) -> int:
    from .tune import tune

    vehicle = _vehicle(args)
    config = _run_config(args, vehicle)
    out = _out_dir(args, args.out or f"tune-{args.controller}", command="regen-mj tune",
                   marker="tune.json")
    result = tune(args.controller, config, vehicle, pop=args.pop, gens=args.gens, seed=args.seed,
                  roads=args.roads, nthread=args.nthread, workers=args.workers, comfort=args.comfort,
                  engine=args.engine, dask=args.dask)
    road = config.road
    command = (f"regen-mj tune {args.controller} --pop {args.pop} --gens {args.gens} --roads {args.roads} "
               f"--duration {config.duration:g} --warmup {config.warmup:g} --dt {config.dt:g} --seed {args.seed} "
               f"--road-class {road.road_class} --speed {config.speed:g} --road-convention {road.convention} "
               f"--road-cutoff {road.cutoff_spatial_frequency:g} --road-generator {road.generator}"
               + (f" --vehicle {args.vehicle}" if args.vehicle else "")
               + (f" --load {args.load}" if args.load else "")
               + (f" --generator {args.generator}" if getattr(args, "generator", None) else "")
               + (f" --mr-model {args.mr_model}" if getattr(args, "mr_model", None) else "")
               + (f" --comfort {args.comfort}" if args.comfort != "unweighted" else "")
               + (f" --engine {args.engine}" if args.engine else ""))
    # Which vehicle was tuned: the name or path given (tune.json holds its full parameters).
    vehicle_used = args.vehicle or "default"
    paths = result.write(out, metadata={"command": command, "vehicle": vehicle_used})
    summary = result.describe()
    summary["files"] = [str(p) for p in paths]
    if args.json:
        print(_dumps(summary))
    else:
        chosen = summary["chosen"]
        print(f"tuned {args.controller} on {_describe_run(config, vehicle)}")
        print(f"NSGA-II pop {args.pop} x {args.gens} gens, {summary['evaluations']} evaluations in "
              f"{result.wall_seconds:.1f} s ({summary['sim_steps_per_second']:.3g} sim-steps/s)")
        print("chosen (best psi on the feasible front): "
              + ", ".join(f"{k} = {v:.6g}" for k, v in chosen["parameters"].items()))
        print(_table([("passive", result.passive), (f"{args.controller} tuned", chosen["metrics"])]))
        print(f"psi = {chosen['metrics']['psi']:.4f}" + ("" if chosen["feasible"] else
              "  (NO feasible solution: the least-violating one is given)"))
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    out = _out_dir(args, args.out, command="regen-mj reproduce",
                   marker=("report.md", "table8.json", "tune_lqr", "tune_pid"))
    if args.reference is not None:  # a bad reference fails now, not after the study
        from .files import check_input_file
        from .reference import load_reference

        load_reference(check_input_file(args.reference, "--reference"))
    result = reproduce(out, quick=args.quick, retune=args.tune, seed=args.seed,
                       reference=args.reference, nthread=args.nthread)
    print(f"wrote {result['report']} ({len(result['files'])} files in {out}) in {result['wall_seconds']:.0f} s")
    return 0


# -- response (regen_mj/response.py, docs/comfort.md) ----------------------------------------------
def _add_response_parser(sub) -> None:
    resp = sub.add_parser("response", help="transmissibilities vs frequency: exact (linear laws) and H1 from simulation")
    resp.add_argument("--controller", default=None,
                      help=f"{', '.join(_controller_names())} (default: the --weights file's, else passive)")
    resp.add_argument("--current", type=_nonnegative, default=None,
                      help="constant-current: ELEMRD coil current [A] (default 0)")
    _add_controller_options(resp)
    _add_vehicle(resp)
    resp.add_argument("--damping", type=_nonnegative, default=None,
                      help="passive damper [N s/m] (default: the vehicle's passive_damping, 1500)")
    resp.add_argument("--method", choices=("auto", "exact", "h1", "sine"), default="auto",
                      help="exact: linear theory (passive, unclipped LQR); h1: white-velocity-road estimate "
                           "from simulation; sine: stepped sines at each --amplitude; auto (default): exact "
                           "and h1 where the law is linear, else h1")
    resp.add_argument("--amplitude", type=_positive, nargs="+", default=[0.01],
                      help="stepped sines: road amplitude(s) [m] (default 0.01)")
    resp.add_argument("--points", type=integer_at_least(2), default=16,
                      help="stepped sines: log-spaced frequencies from fmin to fmax (default 16)")
    resp.add_argument("--road-class", default="C", help="ISO 8608 class A-H of the white-velocity road (default C)")
    resp.add_argument("--speed", type=_positive, default=20.0, help="vehicle speed [m/s] (default 20)")
    resp.add_argument("--duration", type=_positive, default=205.0, help="simulated time for h1 [s] (default 205)")
    resp.add_argument("--warmup", type=_nonnegative, default=5.0, help="dropped start of the record [s] (default 5)")
    resp.add_argument("--dt", type=_positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    resp.add_argument("--seed", type=_seed, default=0, help="road seed (default 0)")
    resp.add_argument("--segment", type=_positive, default=20.0,
                      help="Welch segment length [s] (default 20: 0.05 Hz resolution)")
    resp.add_argument("--fmin", type=_positive, default=0.1, help="lowest frequency reported [Hz] (default 0.1)")
    resp.add_argument("--fmax", type=_positive, default=50.0, help="highest frequency reported [Hz] (default 50)")
    resp.add_argument("--plot", metavar="FILE", help="write the log-log transmissibility figure (PNG, SVG, PDF)")
    resp.add_argument("--json", action="store_true", help="print one JSON object")
    resp.add_argument("--force", action="store_true", help="overwrite an existing --plot file")


def cmd_response(args: argparse.Namespace) -> int:
    import numpy as np

    from .model import check_timestep
    from .response import QUANTITIES, UNITS, estimate_response, exact_response, linear_gain, plot_responses
    from .road import RoadSpec

    if args.fmin >= args.fmax:
        raise ParameterError(f"--fmin {args.fmin:g} Hz, --fmax {args.fmax:g} Hz: accepted is fmin < fmax")
    if args.plot:
        from .files import check_output_file

        check_output_file(args.plot, "--plot", (".png", ".svg", ".pdf"), force=args.force)
    RoadSpec(road_class=args.road_class)  # check the class before any work
    vehicle = _vehicle(args)
    _check_current(args.current, vehicle)
    controller = _controller(args, vehicle)
    name = controller.describe()["controller"]
    if name == "constant-current":
        name = f"ELEMRD {float(controller.describe().get('current', 0.0)):g} A"
    gain = linear_gain(controller)
    if args.method == "exact" and gain is None:
        raise ParameterError(f"--method exact: controller {name!r} is not a linear state feedback; "
                             "accepted are passive and lqr (unclipped), or use --method h1")
    responses = []
    if args.method == "sine":
        from .response import stepped_sine_response

        check_timestep(args.dt, vehicle)
        for amplitude in args.amplitude:
            responses.append(stepped_sine_response(
                controller, vehicle, frequencies=np.geomspace(args.fmin, args.fmax, args.points),
                amplitude=amplitude, speed=args.speed, dt=args.dt,
                label=f"{name}: stepped sines, {amplitude * 1e3:g} mm"))
    if args.method in ("auto", "h1"):
        check_timestep(args.dt, vehicle)
        estimate = estimate_response(controller, vehicle, road_class=args.road_class, speed=args.speed,
                                     duration=args.duration, warmup=args.warmup, dt=args.dt, seed=args.seed,
                                     segment_seconds=args.segment, label=f"{name}: H1 from simulation")
        responses.append(estimate)
    if gain is not None and args.method in ("auto", "exact", "sine"):
        clipped = name.startswith("lqr") and not getattr(controller, "active", True)
        frequency = np.geomspace(args.fmin, args.fmax, 400)
        responses.insert(0, exact_response(vehicle.car, gain, frequency,
                                           label=f"{name}{' unclipped' if clipped else ''}: exact (linear theory)"))
    if name != "passive":  # the field's reference curve: the passive car, exact
        from regen_mj.controllers import PassiveDamper

        damping = damping_of(args, vehicle)
        reference = exact_response(vehicle.car, linear_gain(PassiveDamper(damping)),
                                   np.geomspace(args.fmin, args.fmax, 400),
                                   label=f"passive {damping:g} N s/m: exact (reference)")
        reference.details["reference"] = True
        responses.append(reference)
    for r in responses:  # report only the asked-for band
        keep = (r.frequency >= args.fmin) & (r.frequency <= args.fmax)
        r.frequency = r.frequency[keep]
        for table in (r.values, r.coherence, r.error):
            for q in list(table):
                table[q] = table[q][keep]
    if args.plot:
        plot_responses(responses, args.plot, fmin=args.fmin, fmax=args.fmax)
    if args.json:
        print(_dumps({"controller": controller.describe(), "responses": [r.as_dict() for r in responses],
                      **({"plot": args.plot} if args.plot else {})}))
        return 0
    modes = responses[0].modes_hz
    print(f"transmissibility per unit road height, controller {name}; modes {modes[0]:.3f} Hz (body), "
          f"{modes[1]:.2f} Hz (wheel hop)")
    for r in responses:
        print(f"{r.label}:")
        for q in QUANTITIES:
            mag = r.magnitude(q)
            at = [float(np.interp(f, r.frequency, mag)) for f in modes]
            i = int(np.argmax(mag))
            print(f"  {q:<18} [{UNITS[q]}]  peak {_fmt(float(mag[i]))} at {r.frequency[i]:.3g} Hz; "
                  f"at the modes {_fmt(at[0])}, {_fmt(at[1])}"
                  + (f"; coherence at the body mode {float(np.interp(modes[0], r.frequency, r.coherence[q])):.3f}"
                     if q in r.coherence else ""))
    if args.plot:
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0


# -- leaderboard (regen_mj/leaderboard.py) --------------------------------------------------------
def _add_leaderboard_parser(sub) -> None:
    board = sub.add_parser("leaderboard", help="every controller on road classes x speeds, common roads: table + heatmap")
    board.add_argument("--classes", nargs="+", default=["B", "C", "D", "E"], help="ISO 8608 classes (default B C D E)")
    board.add_argument("--speeds", type=_positive, nargs="+", default=[10.0, 20.0, 30.0],
                       help="vehicle speeds [m/s] (default 10 20 30)")
    board.add_argument("--roads", type=integer_at_least(2), default=4,
                       help="common random roads per condition, seeds SEED.. (default 4)")
    board.add_argument("--seed", type=_seed, default=0, help="first road seed (default 0)")
    board.add_argument("--duration", type=_positive, default=30.0, help="simulated time per road [s] (default 30)")
    board.add_argument("--warmup", type=_nonnegative, default=5.0, help="metrics skip the first WARMUP s (default 5)")
    board.add_argument("--dt", type=_positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    board.add_argument("--nthread", type=integer_at_least(0), default=0, help="Batch threads (default: all cores)")
    board.add_argument("--quick", action="store_true", help="classes C D, 20 m/s, 2 roads x 8 s (a smoke run)")
    board.add_argument("--out", metavar="DIR", default="leaderboard", help="output folder (default leaderboard)")
    board.add_argument("--json", action="store_true", help="print the results as one JSON object")
    board.add_argument("--force", action="store_true", help="overwrite an earlier leaderboard in --out")
    _add_vehicle(board)


def cmd_leaderboard(args: argparse.Namespace) -> int:
    from .leaderboard import run_leaderboard
    from .model import check_timestep

    out = _out_dir(args, args.out, command="regen-mj leaderboard", marker="leaderboard.json")
    vehicle = _vehicle(args)
    check_timestep(args.dt, vehicle)
    classes, speeds, roads, duration = args.classes, args.speeds, args.roads, args.duration
    if args.quick:
        classes, speeds, roads, duration = ["C", "D"], [20.0], 2, 8.0
    if not args.warmup < duration:
        raise ParameterError(f"--warmup {args.warmup:g}: accepted range is below --duration ({duration:g} s)")
    board = run_leaderboard(None, vehicle, road_classes=[c.upper() for c in classes], speeds=speeds, nroads=roads,
                            seed=args.seed, duration=duration, warmup=args.warmup, dt=args.dt, nthread=args.nthread)
    paths = board.write(out)
    if args.json:
        print(_dumps({**board.describe(), "files": [str(p) for p in paths]}))
    else:
        print(f"psi (paper's score against passive on the same roads), mean +- s.e. over {roads} roads "
              f"x {duration:g} s; {board.wall_seconds:.0f} s")
        print(board.markdown("psi"))
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_generator(args: argparse.Namespace) -> int:
    from .generator.cli import run_command

    _require_generator_extra(args.generator_command)
    return run_command(args)


# What each generator sub-command imports beyond the core install (the `generator` extra).
GENERATOR_MODULES = {"fem": ("skfem", "gmsh"), "study": ("skfem", "gmsh", "sklearn")}


def _require_generator_extra(command: str) -> None:
    import importlib.util

    missing = []
    for module in GENERATOR_MODULES.get(command, ()):
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            missing.append(module)
    if missing:
        raise ParameterError(f"regen-mj generator needs the generator extra: pip install 'regen-mj[generator]' "
                             f"(missing: {', '.join(missing)})")


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import cmd_sweep as run_sweep

    return run_sweep(args)


def cmd_presets(args: argparse.Namespace) -> int:
    from .presets import KINDS, available, describe, packaged

    table = {kind: {name: {"description": describe(kind, name), "path": str(packaged(kind, name))}
                    for name in available(kind)} for kind in KINDS}
    if args.json:
        print(_dumps(table))
        return 0
    for kind, entries in table.items():
        print(f"{kind} (--{kind} NAME): {KINDS[kind][3]}")
        width = max(map(len, entries), default=0)
        for name, entry in entries.items():
            print(f"  {name:<{width}}  {entry['description']}")
        if not entries:
            print("  (none shipped)")
    return 0


COMMANDS = {"generator": cmd_generator, "run": cmd_run, "view": cmd_view, "log": cmd_log, "compare": cmd_compare, "rig": cmd_rig, "analytic": cmd_analytic,
            "bench": cmd_bench, "tune": cmd_tune, "reproduce": cmd_reproduce, "presets": cmd_presets,
            "response": cmd_response, "leaderboard": cmd_leaderboard, "sweep": cmd_sweep}


def cmd_episode(args: argparse.Namespace) -> int:
    from .episode_cli import cmd_episode as episode  # regen_mj/episode_cli.py

    return episode(args)


COMMANDS["episode"] = cmd_episode


def _stdout_gone() -> None:
    """stdout is a closed pipe: point it at /dev/null so that the interpreter's final flush
    does not print a second error (Python's documented recipe for SIGPIPE)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; errors end with one line on stderr and the status of `regen_mj.errors`
    (2 bad input, 3 simulation, 4 output, 5 helper process; 130 Ctrl-C, 143 SIGTERM)."""
    with interrupts.handled():  # SIGTERM raises, so every `finally` runs (regen_mj/interrupts.py)
        return _main(argv)


def _interrupted(exc: KeyboardInterrupt) -> int:
    signum = interrupts.signum_of(exc)
    what = "terminated" if signum == signal.SIGTERM else "interrupted"
    print(f"regen-mj: {what}" + (f"; {exc}" if str(exc) else ""), file=sys.stderr)
    return 128 + signum


def _main(argv: Sequence[str] | None) -> int:
    import errno

    try:
        from .progress import quiet

        args = build_parser().parse_args(argv)
        for option in ("html", "mcap", "plot", "out"):  # '' would read as "not given" and write nothing
            if getattr(args, option, None) is not None and not str(getattr(args, option)).strip():
                raise ParameterError(f"--{option} '': an empty path is no file or folder name")
        with quiet(getattr(args, "quiet", False)):
            status = COMMANDS[args.command](args)
        if sys.stdout is None:  # started with stdout closed (>&-): nowhere to print
            raise OSError(errno.EBADF, "standard output is closed")
        sys.stdout.flush()  # a closed pipe or a full disk shows here, not at interpreter exit
        return status
    except RegenMjError as exc:
        message = str(exc)
        print(message if message.startswith("regen-mj") else f"regen-mj: error: {message}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except BrokenPipeError:
        _stdout_gone()
        print("regen-mj: error: output pipe closed before the output was written (broken pipe)",
              file=sys.stderr)
        return OutputError.exit_status
    except OSError as exc:  # ENOSPC, EIO, EACCES, ... on an output: one line, status 4
        if exc.errno == errno.EPIPE:
            _stdout_gone()
        where = repr(exc.filename) if exc.filename else "standard output or a file"
        print(f"regen-mj: error: {where}: {exc.strerror or type(exc).__name__}", file=sys.stderr)
        return OutputError.exit_status
    except RecursionError:
        print("regen-mj: error: an input file is nested too deeply to be read", file=sys.stderr)
        return ParameterError.exit_status
    except MemoryError:
        print("regen-mj: error: out of memory; ask for a shorter run, fewer simulations or a larger "
              "timestep", file=sys.stderr)
        return ParameterError.exit_status
    except Exception as exc:  # an interruption a C extension turned into its own error
        interrupt = interrupts.interruption(exc)
        if interrupt is None:
            raise
        return _interrupted(interrupt)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
