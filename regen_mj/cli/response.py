"""``regen-mj response``: transmissibilities vs frequency (regen_mj/response.py, docs/comfort.md)."""

from __future__ import annotations

import argparse
import sys

from ..params import ParameterError
from .options import (
    add_controller_options, add_vehicle, check_current, controller_names, controller_of, damping_of,
    integer_at_least, nonnegative, positive, seed, vehicle_of,
)
from .output import dumps, fmt


def add_parser(sub) -> None:
    resp = sub.add_parser("response", help="transmissibilities vs frequency: exact (linear laws) and H1 from simulation")
    resp.add_argument("--controller", default=None,
                      help=f"{', '.join(controller_names())} (default: the --weights file's, else passive)")
    resp.add_argument("--current", type=nonnegative, default=None,
                      help="constant-current: ELEMRD coil current [A] (default 0)")
    add_controller_options(resp)
    add_vehicle(resp)
    resp.add_argument("--damping", type=nonnegative, default=None,
                      help="passive damper [N s/m] (default: the vehicle's passive_damping, 1500)")
    resp.add_argument("--method", choices=("auto", "exact", "h1", "sine"), default="auto",
                      help="exact: linear theory (passive, unclipped LQR); h1: white-velocity-road estimate "
                           "from simulation; sine: stepped sines at each --amplitude; auto (default): exact "
                           "and h1 where the law is linear, else h1")
    resp.add_argument("--amplitude", type=positive, nargs="+", default=[0.01],
                      help="stepped sines: road amplitude(s) [m] (default 0.01)")
    resp.add_argument("--points", type=integer_at_least(2), default=16,
                      help="stepped sines: log-spaced frequencies from fmin to fmax (default 16)")
    resp.add_argument("--road-class", default="C", help="ISO 8608 class A-H of the white-velocity road (default C)")
    resp.add_argument("--speed", type=positive, default=20.0, help="vehicle speed [m/s] (default 20)")
    resp.add_argument("--duration", type=positive, default=205.0, help="simulated time for h1 [s] (default 205)")
    resp.add_argument("--warmup", type=nonnegative, default=5.0, help="dropped start of the record [s] (default 5)")
    resp.add_argument("--dt", type=positive, default=5e-4, help="physics timestep [s] (default 0.0005)")
    resp.add_argument("--seed", type=seed, default=0, help="road seed (default 0)")
    resp.add_argument("--segment", type=positive, default=20.0,
                      help="Welch segment length [s] (default 20: 0.05 Hz resolution)")
    resp.add_argument("--fmin", type=positive, default=0.1, help="lowest frequency reported [Hz] (default 0.1)")
    resp.add_argument("--fmax", type=positive, default=50.0, help="highest frequency reported [Hz] (default 50)")
    resp.add_argument("--plot", metavar="FILE", help="write the log-log transmissibility figure (PNG, SVG, PDF)")
    resp.add_argument("--json", action="store_true", help="print one JSON object")
    resp.add_argument("--force", action="store_true", help="overwrite an existing --plot file")


def cmd(args: argparse.Namespace) -> int:
    import numpy as np

    from ..model import check_timestep
    from ..response import QUANTITIES, UNITS, estimate_response, exact_response, linear_gain, plot_responses
    from ..road import RoadSpec

    if args.fmin >= args.fmax:
        raise ParameterError(f"--fmin {args.fmin:g} Hz, --fmax {args.fmax:g} Hz: accepted is fmin < fmax")
    if args.plot:
        from ..files import check_output_file

        check_output_file(args.plot, "--plot", (".png", ".svg", ".pdf"), force=args.force)
    RoadSpec(road_class=args.road_class)  # check the class before any work
    vehicle = vehicle_of(args)
    check_current(args.current, vehicle)
    controller = controller_of(args, vehicle)
    name = controller.describe()["controller"]
    if name == "constant-current":
        name = f"ELEMRD {float(controller.describe().get('current', 0.0)):g} A"
    gain = linear_gain(controller)
    if args.method == "exact" and gain is None:
        raise ParameterError(f"--method exact: controller {name!r} is not a linear state feedback; "
                             "accepted are passive and lqr (unclipped), or use --method h1")
    responses = []
    if args.method == "sine":
        from ..response import stepped_sine_response

        check_timestep(args.dt, vehicle)
        for amplitude in args.amplitude:
            responses.append(stepped_sine_response(
                controller, vehicle, frequencies=np.geomspace(args.fmin, args.fmax, args.points),
                amplitude=amplitude, speed=args.speed, dt=args.dt,
                label=f"{name}: stepped sines, {amplitude * 1e3:g} mm"))
    if args.method in ("auto", "h1"):
        check_timestep(args.dt, vehicle)
        estimate = estimate_response(controller, vehicle, road_class=args.road_class, speed=args.speed,
                                     duration=args.duration, warmup=args.warmup, dt=args.dt, seed=args.seed,
                                     segment_seconds=args.segment, label=f"{name}: H1 from simulation")
        responses.append(estimate)
    if gain is not None and args.method in ("auto", "exact", "sine"):
        clipped = name.startswith("lqr") and not getattr(controller, "active", True)
        frequency = np.geomspace(args.fmin, args.fmax, 400)
        responses.insert(0, exact_response(vehicle.car, gain, frequency,
                                           label=f"{name}{' unclipped' if clipped else ''}: exact (linear theory)"))
    if name != "passive":  # the field's reference curve: the passive car, exact
        from regen_mj.controllers import PassiveDamper

        damping = damping_of(args, vehicle)
        reference = exact_response(vehicle.car, linear_gain(PassiveDamper(damping)),
                                   np.geomspace(args.fmin, args.fmax, 400),
                                   label=f"passive {damping:g} N s/m: exact (reference)")
        reference.details["reference"] = True
        responses.append(reference)
    for r in responses:  # report only the asked-for band
        keep = (r.frequency >= args.fmin) & (r.frequency <= args.fmax)
        r.frequency = r.frequency[keep]
        for table in (r.values, r.coherence, r.error):
            for q in list(table):
                table[q] = table[q][keep]
    if args.plot:
        plot_responses(responses, args.plot, fmin=args.fmin, fmax=args.fmax)
    if args.json:
        print(dumps({"controller": controller.describe(), "responses": [r.as_dict() for r in responses],
                      **({"plot": args.plot} if args.plot else {})}))
        return 0
    modes = responses[0].modes_hz
    print(f"transmissibility per unit road height, controller {name}; modes {modes[0]:.3f} Hz (body), "
          f"{modes[1]:.2f} Hz (wheel hop)")
    for r in responses:
        print(f"{r.label}:")
        for q in QUANTITIES:
            mag = r.magnitude(q)
            at = [float(np.interp(f, r.frequency, mag)) for f in modes]
            i = int(np.argmax(mag))
            print(f"  {q:<18} [{UNITS[q]}]  peak {fmt(float(mag[i]))} at {r.frequency[i]:.3g} Hz; "
                  f"at the modes {fmt(at[0])}, {fmt(at[1])}"
                  + (f"; coherence at the body mode {float(np.interp(modes[0], r.frequency, r.coherence[q])):.3f}"
                     if q in r.coherence else ""))
    if args.plot:
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
