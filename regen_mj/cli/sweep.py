"""``regen-mj sweep``: a grid or list of runs from a TOML spec (the work is regen_mj/sweep/, docs/sweep.md).

The parser imports neither numpy nor Dask; they load when the command runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .options import MAX_THREADS, integer_at_least


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="a grid or list of runs from a TOML spec, in batches; resumable "
                                     "(docs/sweep.md)")
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (docs/sweep.md)")
    p.add_argument("--out", metavar="DIR", required=True,
                   help="output folder: parts/, results.parquet, summary.csv/.json, heatmaps; an "
                        "interrupted sweep of the same spec resumes there")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run on Dask: local:N (N worker processes on 127.0.0.1) or a scheduler's "
                        "tcp://HOST:PORT (default: here, one task after another)")
    p.add_argument("--nthread", type=integer_at_least(0, MAX_THREADS), default=None,
                   help="threads of each batch (default: all cores here, 1 on a Dask worker)")
    p.add_argument("--force", action="store_true",
                   help="the folder holds a sweep of another spec or regen-mj: discard it and start again")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def cmd(args: argparse.Namespace) -> int:
    from ..serialize import jsonable
    from ..sweep import RESULTS, SUMMARY_CSV, SUMMARY_JSON, sweep

    summary = sweep(args.spec, args.out, dask=args.dask, nthread=args.nthread, force=args.force)
    if args.json:
        print(json.dumps(jsonable({k: v for k, v in summary.items() if k != "cells"}, nan_to_none=True),
                         allow_nan=False))
        return 0
    s = summary["session"]
    rate = f", {s['runs_per_s']:.3g} runs/s" if s.get("runs_per_s") else ""
    print(f"sweep {summary['spec']}: {summary['runs']} runs ({summary['computed_now']} computed now"
          f"{rate}, {summary['resumed']} from earlier parts) in {len(summary['cells'])} cells")
    if summary["failed_runs"]:
        print(f"{len(summary['failed_runs'])} run(s) failed (their error is in the table): "
              + "; ".join(f"row {f['row']}: {f['error']}" for f in summary["failed_runs"][:3]), file=sys.stderr)
    if summary["retried"]:
        print("retried after a lost worker: " + ", ".join(f"{r['part']} ({r['reschedules']}x)"
                                                           for r in summary["retried"]))
    for note in summary["notes"]:
        print(note, file=sys.stderr)
    regime = summary["regime_warnings"]
    if regime:  # run warns per run; a sweep says it once, the rows are in summary.json
        keys = sorted({c for r in regime for c in r["fractions"]})
        print(f"regen-mj: warning: {len(regime)} of {summary['runs']} runs spent more than 1 % of their time "
              f"outside the model's valid regime ({', '.join(keys)}; travel beyond the stroke limit is the "
              f"bump stop at work on a car that has them): rows {[r['row'] for r in regime][:10]}"
              f"{' ...' if len(regime) > 10 else ''}, listed in {SUMMARY_JSON} 'regime_warnings'",
              file=sys.stderr)
    print(f"wrote {args.out}/: {RESULTS}, {SUMMARY_CSV}, {SUMMARY_JSON}"
          + (", " + ", ".join(Path(f).name for f in summary["figures"]) if summary["figures"] else ""))
    return 0
