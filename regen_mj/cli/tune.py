"""``regen-mj tune``: NSGA-II tuning of a controller (regen_mj/tune.py)."""

from __future__ import annotations

import argparse

from .options import (
    MAX_THREADS, add_force, add_road, add_vehicle, integer_at_least, nonnegative, positive, run_config,
    seed, vehicle_of,
)
from .output import describe_run, dumps, out_dir, table


def add_parser(sub) -> None:
    tunable = ("lqr", "pid", "constant-current", "passive", "add", "sh-add", "lqr-preview",
               "lqr-kalman")  # regen_mj.tune.TUNABLE (it loads MuJoCo)
    tune = sub.add_parser("tune", help="NSGA-II tuning of a controller on the paper's problem (pymoo)")
    tune.add_argument("controller", choices=tunable, help="what to tune (lqr: q1, q2, q3; pid: kp, ki, kd)")
    tune.add_argument("--pop", type=integer_at_least(4), default=64, help="population size (default 64)")
    tune.add_argument("--gens", type=integer_at_least(1), default=50, help="generations (default 50)")
    tune.add_argument("--roads", type=integer_at_least(1), default=1,
                      help="common random roads per candidate, seeds SEED, SEED+1, ... (default 1)")
    tune.add_argument("--nthread", type=integer_at_least(0, MAX_THREADS), default=0,
                      help="Batch threads (default: all cores)")
    tune.add_argument("--workers", type=integer_at_least(1, MAX_THREADS), default=1,
                      help="split each generation's batch over N processes (same results; default 1)")
    tune.add_argument("--dask", metavar="ADDRESS", default=None,
                      help="split each generation over a Dask cluster: local:N or tcp://HOST:PORT (docs/sweep.md)")
    tune.add_argument("--out", metavar="DIR", default=None, help="output folder (default tune-CONTROLLER)")
    add_force(tune)
    add_road(tune)
    add_vehicle(tune)
    tune.add_argument("--duration", type=positive, default=30.0, help="road length in time [s] (default 30)")
    tune.add_argument("--dt", type=positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    tune.add_argument("--seed", type=seed, default=0, help="pymoo seed and first road seed (default 0)")
    tune.add_argument("--warmup", type=nonnegative, default=None,
                      help="metrics skip the first WARMUP seconds (default 5, or half the run if shorter)")
    tune.add_argument("--comfort", choices=("unweighted", "wk"), default="unweighted",
                      help="comfort objective: unweighted SMA RMS (the paper's), or wk: the ISO 2631-1 "
                           "Wk-weighted RMS sma_wk_rms (objective, passive constraint and psi)")
    tune.add_argument("--engine", choices=("native", "python"), default=None,
                      help="simulation engine (default: native where the law has a native form)")
    tune.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def cmd(args: argparse.Namespace) -> int:
    from ..tune import tune

    vehicle = vehicle_of(args)
    config = run_config(args, vehicle)
    out = out_dir(args, args.out or f"tune-{args.controller}", command="regen-mj tune",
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
        print(dumps(summary))
    else:
        chosen = summary["chosen"]
        print(f"tuned {args.controller} on {describe_run(config, vehicle)}")
        print(f"NSGA-II pop {args.pop} x {args.gens} gens, {summary['evaluations']} evaluations in "
              f"{result.wall_seconds:.1f} s ({summary['sim_steps_per_second']:.3g} sim-steps/s)")
        print("chosen (best psi on the feasible front): "
              + ", ".join(f"{k} = {v:.6g}" for k, v in chosen["parameters"].items()))
        print(table([("passive", result.passive), (f"{args.controller} tuned", chosen["metrics"])]))
        print(f"psi = {chosen['metrics']['psi']:.4f}" + ("" if chosen["feasible"] else
              "  (NO feasible solution: the least-violating one is given)"))
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0
