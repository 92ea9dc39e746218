"""What a controller sees and returns, and how controllers are found by name.

A controller is any object with an ``output`` attribute ("current" or "force"), a
``reset(nsim, dt)`` method and ``__call__(observation) -> (nsim,) array``:

* ``output = "current"``: the MR excitation current I [A] of the ELEMRD (the real control input);
  the engine clips it to [0, I_max] and applies the ELEMRD law.
* ``output = "force"``: an ideal strut force F [N] applied as is (the passive reference damper);
  no ELEMRD, so no regenerated power.

Controllers live in the ``controllers`` package (which depends on regen_mj, never the reverse)
and are registered under the entry-point group ``regen_mj.controllers`` in pyproject.toml, so the
CLI and the batch engine find them by name without importing them here.
"""

from __future__ import annotations

import functools
from importlib import metadata
from typing import Any, Protocol, Sequence

import numpy as np

from .errors import NotFoundError

ENTRY_POINT_GROUP = "regen_mj.controllers"


class Observation:
    """Live (nsim,) views of the state at the current step; read them, do not keep them.

    Measurable: what sensors on a car give. Privileged: what only a simulator knows, for
    full-state controllers (kept apart so a policy's inputs are explicit). Derived signals are
    computed only when a controller reads them, so a controller pays for what it uses.
    """

    __slots__ = ("time", "body_position", "suspension_deflection", "suspension_velocity",
                 "body_velocity", "body_acceleration", "road_height", "wheel_acceleration",
                 "road_ahead")

    def __init__(self, *, body_position: np.ndarray, suspension_deflection: np.ndarray,
                 suspension_velocity: np.ndarray, body_velocity: np.ndarray,
                 body_acceleration: np.ndarray, road_height: np.ndarray, time: float = 0.0,
                 wheel_acceleration: np.ndarray | None = None,
                 road_ahead: RoadAhead | None = None):
        self.time = time  # [s]
        self.body_position = body_position  # zs from static equilibrium [m]
        self.suspension_deflection = suspension_deflection  # zs - zt from static equilibrium [m]
        self.suspension_velocity = suspension_velocity  # v = zs' - zt' [m/s]
        self.body_velocity = body_velocity  # zs' [m/s]
        self.body_acceleration = body_acceleration  # zs'' of the previous step [m/s^2]
        self.road_height = road_height  # privileged: zr under the contact patch [m]
        # zt'' of the previous step [m/s^2] (wheel accelerometer); None where an engine has none.
        self.wheel_acceleration = wheel_acceleration
        # Privileged: the road in front of the contact patch (preview laws); None where an engine
        # does not show it (the full car, the native engine).
        self.road_ahead = road_ahead

    @property
    def wheel_velocity(self) -> np.ndarray:
        """zt' [m/s] (measurable: integrated wheel accelerometer)."""
        return self.body_velocity - self.suspension_velocity

    @property
    def tire_deflection(self) -> np.ndarray:
        """Privileged: zt - zr [m] from static equilibrium."""
        return self.body_position - self.suspension_deflection - self.road_height


class RoadAhead:
    """Privileged: the road ahead of every simulation's contact patch (the profile is known).

    The engine passes its roads (`RoadProfile` or `RoadStream`, sharing one grid), which road each
    simulation drives on and the speed; the patch is at x = u t. Heights are linear between the
    road's samples, as the engine reads them under the patch. Beyond the end of the road the last
    height holds (nothing is known there: the road is flat).
    """

    BUFFER_SAMPLES = 8192  # samples kept per road; read again when a window leaves them

    def __init__(self, roads: Sequence[Any], road_index: np.ndarray, speed: float):
        first = roads[0]
        self.roads, self.speed = list(roads), float(speed)
        self.road_index = np.asarray(road_index, dtype=np.int64)
        self.spacing, self.start, self.nx = float(first.spacing), float(first.start), int(first.nx)
        self._first = 0
        self._buffer = np.zeros((len(self.roads), 0))

    def _window(self, i0: int, i1: int) -> np.ndarray:
        """Samples i0 <= k < i1 of every road, (nroads, i1 - i0), the last height past the end."""
        if not (self._first <= i0 and i1 <= self._first + self._buffer.shape[1]):
            from .road import profile_samples

            first, size = i0, max(self.BUFFER_SAMPLES, 4 * (i1 - i0))
            stop = min(first + size, self.nx)
            rows = [profile_samples(r, first, stop) for r in self.roads]
            buffer = np.empty((len(rows), size))
            for row, samples in zip(buffer, rows):
                row[:len(samples)] = samples
                row[len(samples):] = samples[-1]
            self._first, self._buffer = first, buffer
        return self._buffer[:, i0 - self._first:i1 - self._first]

    def heights(self, time: float, offsets: np.ndarray) -> np.ndarray:
        """zr [m] at ``offsets`` [m] (>= 0, increasing) ahead of the patch at ``time`` [s], (nsim, m)."""
        grid = (self.speed * time + np.asarray(offsets, dtype=float) - self.start) / self.spacing
        j = np.minimum(grid.astype(np.int64), self.nx - 1)
        w = grid - j
        j0 = int(j[0])
        window = self._window(j0, int(j[-1]) + 2)
        j = j - j0
        per_road = window[:, j] * (1.0 - w) + window[:, j + 1] * w
        return per_road[self.road_index]


class Controller(Protocol):
    output: str  # "current" or "force"

    def reset(self, nsim: int, dt: float) -> None: ...

    def __call__(self, observation: Observation) -> np.ndarray: ...

    def describe(self) -> dict[str, Any]: ...


def controller_names() -> list[str]:
    """Names registered under the ``regen_mj.controllers`` entry-point group."""
    return sorted(ep.name for ep in metadata.entry_points(group=ENTRY_POINT_GROUP))


@functools.lru_cache(maxsize=1)
def _registered() -> dict[str, Any]:
    """The ``regen_mj.controllers`` entry points by name (the first of a name), read once: reading
    them costs about 15 ms, paid by every controller a tuning generation builds."""
    found: dict[str, Any] = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep)
    return found


def make_controller(name: str, **kwargs: Any) -> Controller:
    """Instantiate the controller registered as ``name`` with keyword options.

    An option the controller does not take is a ParameterError naming it and the accepted ones
    (not the TypeError of the call), and ``vehicle`` must be a `VehicleParams` where it is taken."""
    import inspect

    from .errors import ParameterError

    if not isinstance(name, str):
        raise ParameterError(f"controller = {name!r}: accepted is a name ({', '.join(controller_names())})")
    if name not in _registered():
        _registered.cache_clear()  # installed since the last look?
    found = _registered().get(name)
    if found is None:
        raise NotFoundError("controller", name, controller_names())
    factory = found.load()
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # a builtin or C factory: let it speak
        return factory(**kwargs)
    accepted = [p.name for p in signature.parameters.values()
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    takes_any = any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values())
    unknown = [key for key in kwargs if key not in accepted]
    if unknown and not takes_any:
        raise ParameterError(f"controller {name!r}: option {unknown[0]} = {kwargs[unknown[0]]!r} is not one it "
                             f"takes (accepted: {', '.join(accepted) or 'none'})")
    vehicle = kwargs.get("vehicle")
    if vehicle is not None:
        from .params import VehicleParams

        if not isinstance(vehicle, VehicleParams):
            raise ParameterError(f"vehicle = {vehicle!r}: accepted is a regen_mj.params.VehicleParams "
                                 "(regen_mj.params.load_vehicle reads one by name or file)")
    return factory(**kwargs)
