"""``regen-mj episode``: a dm-control task episode with a controller as the policy, and its replay.

```sh
regen-mj episode --task quarter_car/ride --controller skyhook --duration 5 --html ride.html
regen-mj episode --task full_car/roll_bump --controller full-car-lqr --view   # Ctrl-C ends it
regen-mj episode --task quarter_car/bump --controller passive --steps 200 --json
```

The controller and the vehicle are built as ``regen-mj run`` builds them (`regen_mj.cli.options.controller_of`,
``--vehicle``, ``--load``, ``--generator``; on a full-car task a quarter-car law runs once per axle
and ``full-car-lqr`` drives the four struts, as in ``run --model full_car``), and the task gets
that vehicle; the task is loaded with the action the
controller outputs (``current``, or ``force`` for passive / ``--active``). Everything is checked
before the episode runs, and the HTML file appears only when the episode has finished
(`regen_mj.files`). docs/tasks.md ("Episodes in meshcat").
"""

from __future__ import annotations

import argparse
import inspect
import math
import sys
import time
from typing import Any

from ..errors import NotFoundError, ServiceError
from ..params import ParameterError

HTML_SUFFIXES = (".html", ".htm")


def add_parser(sub) -> None:
    """Add the ``episode`` command to the ``regen-mj`` sub-parsers."""
    from . import options as cli_options

    p = sub.add_parser("episode", help="a dm-control task episode with a controller as the policy; "
                                       "its meshcat replay (--html FILE or --view)")
    p.add_argument("--task", required=True, metavar="DOMAIN/TASK",
                   help="quarter_car/ride, quarter_car/bump, full_car/ride, full_car/roll_bump, "
                        "full_car/pitch_step (docs/tasks.md)")
    p.add_argument("--controller", default=None,
                   help=f"{', '.join(cli_options.controller_names())}, or {cli_options.FULL_CAR_ONLY} on a full_car task "
                        "(default: the --weights file's, else passive)")
    p.add_argument("--current", type=cli_options.nonnegative, default=None,
                   help="constant-current: ELEMRD coil current [A] (default 0)")
    p.add_argument("--damping", type=cli_options.nonnegative, default=None,
                   help="passive: damping [N s/m] (default: the vehicle's passive_damping)")
    cli_options.add_controller_options(p)
    cli_options.add_vehicle(p)
    p.add_argument("--seed", type=cli_options.seed, default=0,
                   help="seeds the task (task_kwargs random): the episode's road seed is drawn from it "
                        "and printed (default 0)")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--duration", type=cli_options.positive, default=None,
                        help="episode length [s] (the task's time limit, run to the end of the agent step "
                             "it falls in, as dm_control does: the JSON's duration is what ran; default the "
                             "task's: ride 10, bump / roll_bump / pitch_step 3)")
    length.add_argument("--steps", type=cli_options.integer_at_least(1), default=None,
                        help="episode length in agent steps (time limit = STEPS x control timestep)")
    p.add_argument("--control-dt", type=cli_options.positive, default=None,
                   help="agent step [s], a multiple of the physics step 0.0005 (default 0.005; at 0.0005 "
                        "the law acts every physics step, as in regen-mj run)")
    p.add_argument("--road-class", default=None, help="ride tasks: ISO 8608 class A-H (default C)")
    p.add_argument("--speed", type=cli_options.positive, default=None,
                   help="vehicle speed [m/s] (default the task's: ride 20, bump tasks 10)")
    p.add_argument("--track-coherence", default=None, choices=("iso", "none", "full"),
                   help="full_car/ride: left/right road coherence (default iso)")
    p.add_argument("--fps", type=cli_options.positive, default=None,
                   help="replay frame rate [1/s] (default one frame per agent step, at most 240)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--html", metavar="FILE", help="write a self-contained meshcat replay (.html, opens offline)")
    out.add_argument("--view", action="store_true",
                     help="serve the meshcat replay on 127.0.0.1 (Ctrl-C ends it)")
    cli_options.add_force(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (the episode summary)")


# task factory keyword <- option, for the options that only some tasks take
_TASK_OPTIONS = (("road_class", "--road-class", "road_class"), ("speed", "--speed", "speed"),
                 ("coherence", "--track-coherence", "track_coherence"))


def parse_task(text: str) -> tuple[str, str]:
    """("domain", "task") of ``DOMAIN/TASK``; NotFoundError (exit 2) listing the tasks otherwise."""
    from ..tasks import ALL_TASKS

    names = [f"{d}/{t}" for d, t in ALL_TASKS]
    domain, _, task = text.partition("/")
    if (domain, task) not in ALL_TASKS:
        raise NotFoundError("--task", text, names)
    return domain, task


def _task_kwargs(args: argparse.Namespace, domain: str, task: str, factory, control_dt: float | None):
    """task_kwargs from the options; an option the task does not take is refused, not ignored."""
    accepted = inspect.signature(factory).parameters
    kwargs: dict[str, Any] = {"random": args.seed}
    for keyword, flag, dest in _TASK_OPTIONS:
        value = getattr(args, dest)
        if value is None:
            continue
        if keyword not in accepted:
            takes = [f for k, f, _ in _TASK_OPTIONS if k in accepted]
            raise ParameterError(f"{flag}: task {domain}/{task} does not take it"
                                 + (f" (it takes {', '.join(takes)})" if takes else ""))
        kwargs[keyword] = value
    timestep = accepted["timestep"].default
    if control_dt is not None:
        ratio = control_dt / timestep
        if not (ratio >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio):
            raise ParameterError(f"--control-dt {control_dt!r} s: accepted is a multiple of the physics "
                                 f"step {timestep:g} s")
    from ..tasks.quarter_car import DEFAULT_CONTROL_TIMESTEP  # both domains' default agent step

    step = control_dt if control_dt is not None else DEFAULT_CONTROL_TIMESTEP
    if args.steps is not None:
        kwargs["time_limit"] = args.steps * step
    elif args.duration is not None:
        kwargs["time_limit"] = args.duration
    from ..limits import check_rollout

    duration = kwargs.get("time_limit", accepted["time_limit"].default)
    _check_event_fits(args, f"{domain}/{task}", accepted, duration, kwargs.get("speed"))
    # The road, the recorded sub-step signals (6 a step, 31 for four struts) and the states.
    speed = kwargs.get("speed", accepted["speed"].default if "speed" in accepted else None)
    check_rollout(duration, timestep, nroads=2 if domain == "quarter_car" else 4, what="the episode",
                  speed=speed)
    if control_dt is not None:
        kwargs["environment_kwargs"] = {"control_timestep": control_dt}
    return kwargs


def _check_event_fits(args: argparse.Namespace, name: str, accepted, duration: float,
                      speed: float | None) -> None:
    """A too short episode for an event task, said in the command's terms (the task's own error
    names its keyword, event_range or start_range, which the command does not expose)."""
    given = (f"--steps {args.steps} ({duration:g} s)" if args.steps is not None
             else f"--duration {duration:g} s")
    if "event_range" in accepted:  # full_car/roll_bump, pitch_step: fronts meet it at t_e in [lo, hi]
        lo, hi = accepted["event_range"].default
        if not duration > hi:
            raise ParameterError(f"{given}: task {name} meets its event at a time drawn from {lo:g} to "
                                 f"{hi:g} s; accepted is an episode longer than {hi:g} s")
    if "start_range" in accepted and "length" in accepted:  # quarter_car/bump: x0 in [lo, hi] m
        lo, hi = accepted["start_range"].default
        length = accepted["length"].default
        u = speed if speed is not None else accepted["speed"].default
        if not hi + length <= u * duration:
            raise ParameterError(f"{given}: task {name} starts its {length:g} m bump between {lo:g} and "
                                 f"{hi:g} m; at {u:g} m/s accepted is an episode of at least "
                                 f"{(hi + length) / u:g} s")


def _controller(args: argparse.Namespace, domain: str):
    """(controller, vehicle keyword, vehicle) for ``domain``: built as ``run`` builds it."""
    from . import options as cli_options

    names = cli_options.controller_names()
    if args.controller is not None and args.controller not in names and args.controller != cli_options.FULL_CAR_ONLY:
        raise NotFoundError("--controller", args.controller, [*names, f"{cli_options.FULL_CAR_ONLY} (full_car tasks)"])
    if domain == "full_car":
        from . import full_car as full_car_cli

        if args.generator:
            raise ParameterError("--generator: accepted only on a quarter_car task (as run: not the full car)")
        params = full_car_cli.full_car_params(args)  # --vehicle, --load, --damping as run applies them
        limit = params.elemrd.max_current
        if args.current is not None and not (0 <= args.current <= limit):
            raise ParameterError(f"current = {args.current!r} A: accepted range is 0 to {limit} A (the MR limit)")
        return full_car_cli.full_car_controller(args, params), "params", params
    if args.controller == cli_options.FULL_CAR_ONLY:
        raise ParameterError(f"--controller {cli_options.FULL_CAR_ONLY} drives the four struts of the full car: "
                             f"accepted on a full_car task (full_car/ride, full_car/roll_bump, "
                             f"full_car/pitch_step), not {domain}")
    cli_options.refuse_unused_elemrd(args)
    vehicle = cli_options.vehicle_of(args)  # --vehicle, --load, --generator as run applies them
    cli_options.check_current(args.current, vehicle)
    return cli_options.controller_of(args, vehicle), "vehicle", vehicle


def cmd(args: argparse.Namespace) -> int:
    from . import output as cli_output

    domain, task = parse_task(args.task)
    from .. import tasks
    from ..tasks import ControllerPolicy

    factory = getattr(tasks, domain).SUITE[task]  # the domain module's registry (regen_mj.tasks)
    control_dt = args.control_dt
    kwargs = _task_kwargs(args, domain, task, factory, control_dt)
    if args.html:
        from ..files import check_output_file

        check_output_file(args.html, "--html", HTML_SUFFIXES, force=args.force)
    elif args.force:
        raise ParameterError("--force applies to --html (the only file episode writes)")
    if args.fps is not None:
        from ..viz.viewer import MAX_FPS

        if args.fps > MAX_FPS:
            raise ParameterError(f"--fps {args.fps!r}: accepted range is 0 < fps <= {MAX_FPS:g}")
        if not (args.html or args.view):
            raise ParameterError("--fps applies to the replay: add --html FILE or --view")
    controller, vehicle_key, vehicle = _controller(args, domain)
    kwargs[vehicle_key] = vehicle
    kwargs["action"] = getattr(controller, "output", "current")
    env = tasks.load(domain, task, task_kwargs=kwargs)
    from ..episode import record_episode

    # max_steps: a time limit of STEPS x dt may round to one step more in dm_control's division.
    recording = record_episode(env, ControllerPolicy(controller, env), max_steps=args.steps)
    name = controller.describe()["controller"]
    summary = {"task": f"{domain}/{task}", "controller": name, "seed": args.seed, **recording.summary()}
    title = f"regen-mj episode: {domain}/{task}, {name}"
    if args.html:
        recording.write_html(args.html, fps=args.fps, overwrite=args.force, title=title)
        print(f"wrote {args.html}", file=sys.stderr)
    if args.json:  # as run --json: the parameters that ran
        import dataclasses

        summary["vehicle"] = dataclasses.asdict(vehicle)
    if not args.view:
        print(cli_output.dumps(summary) if args.json else _text(summary))
        return 0
    from ..viz.viewer import serve

    with serve(recording.replay(fps=args.fps).commands()) as server:
        if args.json:
            print(cli_output.dumps({"url": server.web_url, **summary}), flush=True)
        else:
            print(_text(summary))
            print(f"meshcat replay: {server.web_url}  (served on 127.0.0.1 only; Ctrl-C ends it)", flush=True)
        while server.process.poll() is None:
            time.sleep(0.2)
        raise ServiceError(f"meshcat server exited with status {server.process.returncode}")


def _text(summary: dict[str, Any]) -> str:
    from .output import fmt

    drawn = ", ".join(f"{k} {summary[k]:.6g}" if isinstance(summary[k], float) else f"{k} {summary[k]}" for k in ("road_seed", "bump_start", "event_time") if k in summary)
    lines = [f"{summary['task']}, controller {summary['controller']}, seed {summary['seed']}"
             + (f" ({drawn})" if drawn else "") + f": {summary['steps']} steps of "
             f"{summary['control_timestep']:g} s ({summary['duration']:g} s)",
             f"{'return':<28}{fmt(summary['return']):>14}",
             f"{'reward per step, mean':<28}{fmt(summary['reward_mean']):>14}"]
    lines += [f"{'  ' + k:<28}{fmt(v):>14}" for k, v in summary["reward_terms"].items()]
    lines.append("metrics over every physics step of the episode (no warm-up):")
    lines += [f"{'  ' + k:<28}{fmt(v):>14}" for k, v in summary["metrics"].items()
              if math.isfinite(v)]
    return "\n".join(lines)
