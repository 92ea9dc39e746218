"""How much the unstated tooth tips matter: cogging and no-load power of the initial design for
open slots and for tooth tips (1 mm high) leaving a smaller slot opening.

    python experiments/generator_tooth_tips.py [--quick] [--turns N] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from regen_mj.generator.characteristic import characterise, metrics, stroke_positions
from regen_mj.generator.fem import MeshSettings
from regen_mj.generator.geometry import initial_geometry


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 positions, two openings")
    ap.add_argument("--turns", type=float, default=546.8, help="turns per coil (default: the study's calibration)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    openings = [None, 0.005] if args.quick else [None, 0.015, 0.010, 0.005, 0.002]
    positions = stroke_positions(5 if args.quick else 17)
    rows = []
    for opening in openings:
        g = initial_geometry().replace(slot_opening=opening)
        m = metrics(characterise(g, positions, mesh=MeshSettings.coarse()), args.turns)
        rows.append({"slot_opening": opening, "power_noload": m["power_noload"],
                     "cogging_peak": m["cogging_peak"], "ke_rms": m["ke_rms"]})
        print(rows[-1], flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=2) + "\n")
    return rows


if __name__ == "__main__":
    main()
