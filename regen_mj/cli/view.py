"""``regen-mj view``: run, then serve the meshcat replay (regen_mj/viz, docs/viewer.md)."""

from __future__ import annotations

import argparse

from .options import (
    add_rollout_options, check_current, controller_of, native_runner, refuse_unused_elemrd, run_config,
    vehicle_of,
)
from .output import describe_run, dumps, table


def add_parser(sub) -> None:
    view = sub.add_parser("view", help="run, then serve the meshcat replay on 127.0.0.1 (Ctrl-C ends it)")
    add_rollout_options(view)


def cmd(args: argparse.Namespace) -> int:
    import time

    from ..rollout import run
    from ..viz.viewer import Replay, serve

    from .full_car import is_full_car, prepare_run, refuse_full_car_options

    replay = Replay()
    if is_full_car(args):
        args, _, config, controller, runner = prepare_run(args)
        result = runner(replay)
        header = (f"full car, {args.scenario} road, {config.speed:g} m/s, {config.duration:g} s; "
                  f"controller {controller.describe()['controller']}")
    else:
        refuse_full_car_options(args)
        refuse_unused_elemrd(args)
        vehicle = vehicle_of(args)
        config = run_config(args, vehicle)
        check_current(args.current, vehicle)
        controller = controller_of(args, vehicle)
        engine = native_runner(args, controller, config, vehicle)
        result = engine(replay) if engine else run(controller, config, vehicle, record=False, sink=replay)
        header = describe_run(config, vehicle) + "\n" + table([(controller.describe()["controller"],
                                                                  result.summary())])
    summary = result.summary()
    with serve(replay.commands()) as server:
        if args.json:
            print(dumps({"url": server.web_url, **summary}), flush=True)
        else:
            print(header)
            print(f"meshcat replay: {server.web_url}  (served on 127.0.0.1 only; Ctrl-C ends it)", flush=True)
        while server.process.poll() is None:
            time.sleep(0.2)
        from ..errors import ServiceError

        raise ServiceError(f"meshcat server exited with status {server.process.returncode}")
