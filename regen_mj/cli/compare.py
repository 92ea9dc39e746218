"""``regen-mj compare``: the passive damper and the ELEMRD at fixed currents on the same road."""

from __future__ import annotations

import argparse

from ..params import ParameterError
from .options import add_run, check_current, damping_of, nonnegative, run_config, vehicle_of
from .output import describe_run, dumps, table, warn_regime


def add_parser(sub) -> None:
    compare = sub.add_parser(
        "compare", help="passive damper and the ELEMRD at fixed currents on the same road, with theory")
    compare.add_argument("--currents", type=nonnegative, nargs="+", default=[0.0, 0.5, 1.0, 1.5],
                         help="ELEMRD coil currents [A] (default 0 0.5 1 1.5)")
    add_run(compare)


def cmd(args: argparse.Namespace) -> int:
    import numpy as np

    from .. import native
    from ..analysis import analytic_report
    from ..control import make_controller

    # The engine `run` uses by default (native: every law here has one), so that the columns equal
    # `run` bit for bit.
    run, run_batch = native.run, native.run_batch
    vehicle = vehicle_of(args)
    config = run_config(args, vehicle)
    for current in args.currents:
        check_current(current, vehicle)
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
        print(dumps({name: col for name, col in columns}))
    else:
        print(describe_run(config, vehicle))
        print(table(columns))
        if exact is not None:
            print("exact passive: linear theory (Lyapunov) for the same road spectrum; the simulated "
                  "passive column differs by the finite realisation.")
    return 0
