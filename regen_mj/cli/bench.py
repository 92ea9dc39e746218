"""``regen-mj bench``: closed-loop Batch throughput (regen_mj/bench.py)."""

from __future__ import annotations

import argparse

from .options import MAX_THREADS, positive
from .output import dumps


def add_parser(sub) -> None:
    bench = sub.add_parser("bench", help="closed-loop Batch throughput against bare mujoco.rollout")
    bench.add_argument("--nsim", type=int, nargs="+", default=[64, 1024],
                       help="batch sizes, each timed (default 64 1024)")
    bench.add_argument("--duration", type=positive, default=2.0, help="simulated time [s] (default 2)")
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
    bench.add_argument("--single-duration", type=positive, default=60.0,
                       help="native: simulated time of the one-run timing against raw mj_step [s] (default 60)")
    bench.add_argument("--json", action="store_true",
                       help="print one JSON object (throughputs in simulation-steps per second, ratios)")


def cmd(args: argparse.Namespace) -> int:
    from ..bench import cmd_bench as bench_command  # regen_mj/bench.py: checks, timings, output

    return bench_command(args, max_threads=MAX_THREADS, dumps=dumps)
