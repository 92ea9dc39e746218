"""``regen-mj leaderboard``: every controller on road classes x speeds (regen_mj/leaderboard.py)."""

from __future__ import annotations

import argparse

from ..params import ParameterError
from .options import add_vehicle, integer_at_least, nonnegative, positive, seed, vehicle_of
from .output import dumps, out_dir


def add_parser(sub) -> None:
    board = sub.add_parser("leaderboard", help="every controller on road classes x speeds, common roads: table + heatmap")
    board.add_argument("--classes", nargs="+", default=["B", "C", "D", "E"], help="ISO 8608 classes (default B C D E)")
    board.add_argument("--speeds", type=positive, nargs="+", default=[10.0, 20.0, 30.0],
                       help="vehicle speeds [m/s] (default 10 20 30)")
    board.add_argument("--roads", type=integer_at_least(2), default=4,
                       help="common random roads per condition, seeds SEED.. (default 4)")
    board.add_argument("--seed", type=seed, default=0, help="first road seed (default 0)")
    board.add_argument("--duration", type=positive, default=30.0, help="simulated time per road [s] (default 30)")
    board.add_argument("--warmup", type=nonnegative, default=5.0, help="metrics skip the first WARMUP s (default 5)")
    board.add_argument("--dt", type=positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    board.add_argument("--nthread", type=integer_at_least(0), default=0, help="Batch threads (default: all cores)")
    board.add_argument("--quick", action="store_true", help="classes C D, 20 m/s, 2 roads x 8 s (a smoke run)")
    board.add_argument("--out", metavar="DIR", default="leaderboard", help="output folder (default leaderboard)")
    board.add_argument("--json", action="store_true", help="print the results as one JSON object")
    board.add_argument("--force", action="store_true", help="overwrite an earlier leaderboard in --out")
    add_vehicle(board)


def cmd(args: argparse.Namespace) -> int:
    from ..leaderboard import run_leaderboard
    from ..model import check_timestep

    out = out_dir(args, args.out, command="regen-mj leaderboard", marker="leaderboard.json")
    vehicle = vehicle_of(args)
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
        print(dumps({**board.describe(), "files": [str(p) for p in paths]}))
    else:
        print(f"psi (paper's score against passive on the same roads), mean +- s.e. over {roads} roads "
              f"x {duration:g} s; {board.wall_seconds:.0f} s")
        print(board.markdown("psi"))
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0
