"""``regen-mj rig``: virtual bench test of the ELEMRD (regen_mj/rig.py)."""

from __future__ import annotations

import argparse

from .options import (
    add_force, add_mr_model, check_current, elemrd_for_load, nonnegative, positive, vehicle_file,
    with_mr_model,
)
from .output import dumps, fmt


def add_parser(sub) -> None:
    rig = sub.add_parser("rig", help="virtual bench test of the ELEMRD (sinusoidal stroke)")
    rig.add_argument("--current", type=nonnegative, nargs="+", required=True, help="coil current(s) [A]")
    rig.add_argument("--frequency", type=positive, required=True, help="[Hz]")
    rig.add_argument("--amplitude", type=positive, required=True, help="stroke amplitude [m]")
    rig.add_argument("--load", default=None,
                     help="open, matched or ohms (default: the --vehicle file's load_resistance if it "
                          "sets one, else open)")
    rig.add_argument("--vehicle", metavar="NAME|FILE",
                     help="a shipped vehicle (listed by regen-mj presets) or a TOML file with [elemrd] overrides")
    rig.add_argument("--json", action="store_true", help="print one JSON object (a list for several currents)")
    rig.add_argument("--plot", metavar="FILE", help="write force-displacement/velocity loops (PNG, SVG, PDF)")
    add_mr_model(rig)
    add_force(rig)


def cmd(args: argparse.Namespace) -> int:
    from ..rig import plot_loops, run_rig

    vehicle = vehicle_file(args)  # refused if degenerate, as for run (regen_mj.stability.check_car)
    params = with_mr_model(args, elemrd_for_load(args, vehicle, "open"))
    for current in args.current:
        check_current(current, vehicle)
    if args.plot:
        from ..files import check_output_file

        check_output_file(args.plot, "--plot", (".png", ".svg", ".pdf"), force=args.force)
    runs = [run_rig(params, current=c, frequency=args.frequency, amplitude=args.amplitude)
            for c in args.current]
    if args.plot:
        plot_loops(runs, args.plot)
    dicts = [r.as_dict() for r, _ in runs]
    if args.json:
        print(dumps(dicts[0] if len(dicts) == 1 else dicts))
    else:
        keys = ("current", "force_peak", "force_max", "emf_rms", "power_noload", "power_load_mean")
        units = ("A", "N", "N", "V", "W", "W")
        print(f"ELEMRD rig: {args.frequency:g} Hz, {args.amplitude * 1e3:g} mm, load {dicts[0]['load_resistance']}")
        print("".join(f"{k + ' [' + u + ']':>22}" for k, u in zip(keys, units)))
        for d in dicts:
            print("".join(f"{fmt(d[k]):>22}" for k in keys))
        print("force_peak: |F| at peak velocity (QC/T 491); force_max: largest |F| in the cycle")
    return 0
