"""``regen-mj log``: summarise an MCAP log written by run --mcap (regen_mj/mcaplog.py, docs/logging.md)."""

from __future__ import annotations

import argparse

from .output import dumps, fmt


def add_parser(sub) -> None:
    log = sub.add_parser("log", help="summarise an MCAP log written by run --mcap (checks that it reads)")
    log.add_argument("file", metavar="FILE", help="an MCAP file written by run --mcap (or its .partial)")
    log.add_argument("--json", action="store_true", help="print one JSON object")


def cmd(args: argparse.Namespace) -> int:
    from ..mcaplog import scan_log

    log = scan_log(args.file)  # chunk by chunk: memory independent of the file's size
    n = log.steps
    out = {
        "file": args.file, "complete": log.complete, "interrupted": log.interrupted, "steps": n,
        "start_s": log.start_s, "end_s": log.end_s,
        "signals": log.signals, "transforms": log.transforms, "metrics": log.metrics,
    }
    if args.json:
        print(dumps(out))
    else:
        state = ("complete" if log.complete and not log.interrupted else
                 "interrupted (kept up to its last step)" if log.interrupted else
                 "cut short (read up to its last complete chunk)")
        span = f"t = {out['start_s']:g} to {out['end_s']:g} s"
        print(f"{args.file}: {state}; {n} steps, {span}; {len(log.signals)} signals; "
              f"{log.transforms} /tf messages")
        for key, value in log.metrics.items():
            print(f"{key:>26}  {fmt(value)}")
    return 0
