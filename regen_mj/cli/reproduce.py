"""``regen-mj reproduce``: the paper's section 5 study (regen_mj/reproduce.py)."""

from __future__ import annotations

import argparse

from .options import MAX_THREADS, add_force, integer_at_least, seed
from .output import out_dir


def add_parser(sub) -> None:
    rep = sub.add_parser("reproduce", help="the paper's section 5 study: Table 8, Figs 11-13 and 19-25, report.md")
    rep.add_argument("--quick", action="store_true", help="short runs and a tiny tuning (about a minute)")
    rep.add_argument("--out", metavar="DIR", default="results", help="output folder (default results)")
    add_force(rep)
    rep.add_argument("--tune", action="store_true",
                     help="re-tune LQR and PID (paper size) instead of using the shipped lqr-tuned and pid-tuned presets")
    rep.add_argument("--seed", type=seed, default=0, help="first road seed (default 0)")
    rep.add_argument("--reference", metavar="FILE", default=None,
                     help="your own copy of the paper's numbers, same format (default: the packaged "
                          "regen_mj/data/wei2025.toml)")
    rep.add_argument("--nthread", type=integer_at_least(0, MAX_THREADS), default=0,
                     help="Batch threads (default: all cores)")


def cmd(args: argparse.Namespace) -> int:
    from ..reproduce import reproduce

    out = out_dir(args, args.out, command="regen-mj reproduce",
                   marker=("report.md", "table8.json", "tune_lqr", "tune_pid"))
    if args.reference is not None:  # a bad reference fails now, not after the study
        from ..files import check_input_file
        from ..reference import load_reference

        load_reference(check_input_file(args.reference, "--reference"))
    result = reproduce(out, quick=args.quick, retune=args.tune, seed=args.seed,
                       reference=args.reference, nthread=args.nthread)
    print(f"wrote {result['report']} ({len(result['files'])} files in {out}) in {result['wall_seconds']:.0f} s")
    return 0
