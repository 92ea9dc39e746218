"""``regen-mj run``: one simulation; its parser is `options.add_run_command` (the sweep builds the same)."""

from __future__ import annotations

import argparse
import dataclasses

from .options import (
    add_run_command, check_current, controller_of, native_runner, refuse_unused_elemrd, run_config,
    vehicle_of,
)
from .output import describe_run, dumps, run_with_outputs, table, warn_regime


def add_parser(sub) -> None:
    add_run_command(sub)


def cmd(args: argparse.Namespace) -> int:
    from .full_car import is_full_car

    if is_full_car(args):
        from .full_car import cmd_run as cmd_run_full_car

        return cmd_run_full_car(args)
    from .full_car import refuse_full_car_options

    refuse_full_car_options(args)
    refuse_unused_elemrd(args)

    vehicle = vehicle_of(args)
    config = run_config(args, vehicle)
    check_current(args.current, vehicle)
    controller = controller_of(args, vehicle)
    result = run_with_outputs(args, controller, config, vehicle, runner=native_runner(args, controller, config, vehicle))
    summary = result.summary()
    summary["vehicle"] = dataclasses.asdict(vehicle)
    warn_regime(summary, bump_stop=vehicle.car.bump_stop)
    if args.json:
        print(dumps(summary))
    else:
        name = controller.describe()["controller"]
        print(describe_run(config, vehicle))
        print(table([(name, summary)]))
    return 0
