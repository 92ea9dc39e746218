"""Argument checks of the task factories and `regen_mj.tasks.load`, before anything is built.

Every bad argument is a `ParameterError` naming it, its value and what is accepted, in the
package's wording (``time_limit = 1e+09 s: ...``), never a TypeError, ZeroDivisionError or a
nan further in. Bools are not numbers here (``time_limit=True`` is not a 1 s episode). The work
and memory of an episode are bounded by the CLI's own bounds (`regen_mj.limits.check_rollout`,
as ``regen-mj episode`` calls it), so a time limit of 1e9 s, a speed of 1e-300 m/s or a timestep
of 1e-9 s is refused in a line instead of running for hours or exhausting the memory.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import validate
from ..errors import ParameterError
from ..road import ROAD_MARGIN

RANDOM_SEED_MAX = 2**32 - 1  # numpy.random.RandomState takes seeds 0 .. 2**32 - 1

ENVIRONMENT_KWARGS = ("control_timestep", "n_sub_steps", "flat_observation", "legacy_step")
"""The keywords of `dm_control.rl.control.Environment` a task takes in ``environment_kwargs``
(physics, task and time_limit are the factory's)."""


def is_real(value: Any) -> bool:
    """An int, float or numpy real, not a bool (``True`` is no time limit)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def not_a_number(value: Any) -> str:
    """" (a bool is not a number here)" for a bool, else "": the end of a message."""
    return " (a bool is not a number here)" if is_bool(value) else ""


def positive(value: Any, name: str, unit: str = "") -> float:
    """``value`` as a float, a finite number > 0, else ParameterError naming ``name``."""
    if not (is_real(value) and math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} = {value!r}{' ' + unit if unit else ''}: accepted range is a finite "
                             f"number > 0{' [' + unit + ']' if unit else ''}{not_a_number(value)}")
    return float(value)


def boolean(value: Any, name: str) -> bool:
    if not is_bool(value):
        raise ParameterError(f"{name} = {value!r}: accepted is True or False")
    return bool(value)


def random_state(value: Any) -> np.random.RandomState:
    """dm_control's ``random``: a RandomState, an integer seed for a new one, or None."""
    if isinstance(value, np.random.RandomState):
        return value
    if value is None or (validate.is_integer(value) and 0 <= value <= RANDOM_SEED_MAX):
        return np.random.RandomState(None if value is None else int(value))
    raise ParameterError(f"random = {value!r}: accepted is None, an integer seed from 0 to {RANDOM_SEED_MAX} "
                         "or a numpy.random.RandomState")


def road_seed(value: Any) -> int | None:
    """A fixed road seed: None or 0 .. `regen_mj.validate.MAX_SEED` (``regen-mj run --seed``'s range)."""
    if value is None:
        return None
    if hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
        value = value.item()
    if not (validate.is_integer(value) and 0 <= value <= validate.MAX_SEED):
        raise ParameterError(f"road_seed = {value!r}: accepted is None or an integer from 0 to "
                             f"{validate.MAX_SEED} (regen-mj run --seed's range)")
    return int(value)


def pair(value: Any, name: str, unit: str) -> tuple[float, float]:
    """A (low, high) pair of finite numbers (the order is the caller's to check)."""
    items = None
    if not isinstance(value, (str, bytes)):
        try:
            items = list(value)
        except TypeError:
            pass
    if items is None or len(items) != 2 or not all(is_real(v) and math.isfinite(v) for v in items):
        raise ParameterError(f"{name} = {value!r} {unit}: accepted is a pair (low, high) of finite numbers")
    return float(items[0]), float(items[1])


def given_scales(scales: Any, names: tuple[str, ...]) -> dict[str, float]:
    """The reward scales a caller set: None, or a dict of some of ``names``, each finite > 0."""
    if scales is None:
        return {}
    if not isinstance(scales, Mapping):
        raise ParameterError(f"scales = {scales!r}: accepted is None or a dict of some of {', '.join(names)}")
    unknown = [key for key in scales if key not in names]
    if unknown:
        raise ParameterError(f"scales {', '.join(map(repr, unknown))}: not a scale of this task; accepted keys "
                             f"are {', '.join(names)}")
    return {key: positive(value, f"scales[{key!r}]") for key, value in scales.items()}


def check_default_scales(scales: Mapping[str, float], given: Mapping[str, float], speed: float) -> None:
    """Default reward scales (those not ``given``) computed from the speed must be finite > 0: at
    1e300 m/s the passive car's stationary RMS is nan, which is the speed's fault, not a scale's."""
    for key, value in scales.items():
        if key not in given and not (math.isfinite(value) and value > 0):
            raise ParameterError(
                f"speed = {speed!r} m/s: the task's default {key} at this speed is {value!r}; accepted is a "
                f"speed at which the default reward scales are finite numbers > 0 (or set scales={{{key!r}: ...}})")


def check_episode(config: Any, nroads: int, name: str) -> None:
    """The episode of ``config`` (a `regen_mj.rollout.RunConfig`: duration = the time limit, dt =
    the timestep) within the CLI's work and memory bounds (`regen_mj.limits.check_rollout`, with
    the ``nroads`` road-sized arrays ``regen-mj episode`` counts: 2 for the quarter car, 4 for the
    full car), and its road of finite length. ``name`` ("quarter_car/ride") leads the message."""
    from ..limits import check_rollout

    u, duration, dt = config.speed, config.duration, config.dt
    given = f"time_limit = {duration!r} s, timestep = {dt!r} s, speed = {u!r} m/s" + (
        f", road_spacing = {config.road_spacing!r} m" if config.road_spacing is not None else "")
    try:
        check_rollout(duration, dt, nroads=nroads, what="the episode", speed=u, spacing=config.road_spacing)
    except ParameterError as error:
        raise ParameterError(f"{name}: {given}: {error}") from None
    # The engine's positions x_k = (u k) dt and the road's end u T + margin, in float64: at 1e308 m/s
    # they overflow (x = inf at the first step) where the bounds above see a short episode.
    steps = duration / dt
    if not (math.isfinite(u * max(steps, 1.0)) and math.isfinite(u * duration + ROAD_MARGIN)):
        raise ParameterError(f"{name}: {given}: the episode's road positions u k dt overflow (u x {steps:.3g} "
                             f"steps = {u * steps:.3g}); accepted is speed x time_limit / timestep below "
                             f"{_FLOAT_MAX:.3g} (float64)")


_FLOAT_MAX = float(np.finfo(np.float64).max)


def environment_kwargs(kwargs: Any, time_limit: float, timestep: float, default_control_timestep: float
                       ) -> dict[str, Any]:
    """``environment_kwargs`` for `dm_control.rl.control.Environment`, checked: only its keywords
    (`ENVIRONMENT_KWARGS`), ``control_timestep`` a multiple of ``timestep`` from one step to the time
    limit, or ``n_sub_steps`` an integer from 1 to the episode's steps (not both); flags bools.
    Without either, the control timestep is ``default_control_timestep``."""
    if kwargs is None:
        kwargs = {}
    if not isinstance(kwargs, Mapping):
        raise ParameterError(f"environment_kwargs = {kwargs!r}: accepted is None or a dict of "
                             f"{', '.join(ENVIRONMENT_KWARGS)}")
    out = dict(kwargs)
    for key in out:
        if key == "time_limit":
            raise ParameterError("environment_kwargs 'time_limit': accepted as the task's own time_limit "
                                 "(task_kwargs={'time_limit': ...}), which sizes the episode's road")
        if key not in ENVIRONMENT_KWARGS:
            raise ParameterError(f"environment_kwargs {key!r}: not a keyword of dm_control's Environment here; "
                                 f"accepted are {', '.join(ENVIRONMENT_KWARGS)}")
    for key in ("flat_observation", "legacy_step"):
        if key in out:
            out[key] = boolean(out[key], f"environment_kwargs[{key!r}]")
    control_timestep, n_sub_steps = out.get("control_timestep"), out.get("n_sub_steps")
    if control_timestep is not None and n_sub_steps is not None:
        raise ParameterError(f"environment_kwargs control_timestep = {control_timestep!r} and n_sub_steps = "
                             f"{n_sub_steps!r}: accepted is one of them (dm_control takes either)")
    steps = int(round(time_limit / timestep))  # physics steps of the episode (RunConfig.nsteps)
    if n_sub_steps is not None:
        if not (validate.is_integer(n_sub_steps) and 1 <= n_sub_steps <= steps):
            raise ParameterError(f"environment_kwargs['n_sub_steps'] = {n_sub_steps!r}: accepted range is an "
                                 f"integer from 1 to {steps} (the episode's physics steps: time_limit "
                                 f"{time_limit:g} s / timestep {timestep:g} s)")
        out["n_sub_steps"] = int(n_sub_steps)
    elif control_timestep is not None:
        ratio = control_timestep / timestep if is_real(control_timestep) and math.isfinite(control_timestep) else 0.0
        if not (1 <= round(ratio) <= steps and abs(ratio - round(ratio)) <= 1e-8):
            raise ParameterError(f"environment_kwargs['control_timestep'] = {control_timestep!r} s: accepted is a "
                                 f"multiple of the physics timestep {timestep:g} s from {timestep:g} s to the time "
                                 f"limit {time_limit:g} s")
        out["control_timestep"] = float(control_timestep)
    else:
        out["control_timestep"] = default_control_timestep
    return out


def task_kwargs(factory: Any, kwargs: Any, name: str) -> dict[str, Any]:
    """``task_kwargs`` for ``factory``: None or a dict of keywords it takes (named, else refused)."""
    import inspect

    if kwargs is None:
        return {}
    if not isinstance(kwargs, Mapping):
        raise ParameterError(f"task_kwargs = {kwargs!r}: accepted is None or a dict of {name}'s keywords")
    accepted = [p for p, v in inspect.signature(factory).parameters.items()
                if v.kind in (v.POSITIONAL_OR_KEYWORD, v.KEYWORD_ONLY)]
    unknown = [key for key in kwargs if key not in accepted]
    if unknown:
        raise ParameterError(f"task_kwargs {', '.join(map(repr, unknown))}: {name} does not take "
                             f"{'it' if len(unknown) == 1 else 'them'}; accepted are {', '.join(accepted)}")
    return dict(kwargs)


def derived_scales(given: Mapping[str, float], compute: Any, speed: float) -> dict[str, float]:
    """``given`` over the defaults ``compute()`` derives from the speed and road (each checked by
    `check_default_scales`). Warnings of that computation (scipy's Lyapunov solver, numpy overflow at
    absurd speeds) are dropped when the speed is refused, passed on when it is not."""
    import warnings

    from ..errors import ParameterError

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            defaults = compute()
        except ParameterError:  # the theory refuses the car at this speed (regen_mj.analysis): the speed's fault
            raise ParameterError(
                f"speed = {speed!r} m/s: the task's default reward scales at this speed are beyond what the "
                "linear theory solves; accepted is a speed at which they are finite numbers > 0 (or set every "
                "scale in scales=...)") from None
    check_default_scales(defaults, given, speed)
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return {**defaults, **given}
