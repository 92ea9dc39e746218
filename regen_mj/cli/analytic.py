"""``regen-mj analytic``: exact stationary RMS of the linear passive car (regen_mj/analysis.py)."""

from __future__ import annotations

import argparse

from .options import add_model_option, add_road, damping_of, nonnegative, road_spec, vehicle_file
from .output import dumps, print_report


def add_parser(sub) -> None:
    analytic = sub.add_parser("analytic", help="exact stationary RMS of the linear passive car (Lyapunov)")
    add_road(analytic, analytic=True)
    analytic.add_argument("--damping", type=nonnegative, default=None,
                          help="[N s/m] (default: the vehicle's passive_damping, 1500)")
    analytic.add_argument("--vehicle", metavar="NAME|FILE",
                          help="a shipped vehicle (listed by regen-mj presets) or a TOML file with [car] overrides")
    analytic.add_argument("--modes", action="store_true", help="also print the natural frequencies")
    analytic.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    add_model_option(analytic)  # --model full_car: the seven modes


def cmd(args: argparse.Namespace) -> int:
    from .full_car import is_full_car

    if is_full_car(args):
        from .full_car import cmd_analytic as cmd_analytic_full_car

        return cmd_analytic_full_car(args)
    from ..analysis import analytic_report

    vehicle = vehicle_file(args)  # refused if degenerate, as for run (regen_mj.stability.check_car)
    report = analytic_report(vehicle.car, damping_of(args, vehicle), road_spec(args), args.speed,
                             modes=args.modes)
    from ..analysis import stationary_wk_rms

    # ISO 2631-1 Wk-weighted SMA RMS [m/s^2], by the frequency-domain integral (docs/comfort.md)
    report["sma_wk_rms"] = stationary_wk_rms(vehicle.car, damping_of(args, vehicle), road_spec(args), args.speed)
    if args.json:
        print(dumps(report))
    else:
        print_report(report)
    return 0
