"""What `regen-mj tune` searches: a tuned parameter's bounds and scale, and a controller's search space.

Below both `regen_mj.tune` (which searches these spaces) and ``controllers/spaces.py`` (which
declares the spaces of the laws beside them), so neither imports the other. Bounds are in the
controller's own units (given in each parameter's ``unit``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from .control import Controller, make_controller
from .params import ParameterError, VehicleParams


@dataclass(frozen=True)
class Parameter:
    """One tuned parameter: its controller keyword, search bounds and scale."""

    name: str  # keyword of the controller factory
    low: float  # lower search bound (controller units)
    high: float  # upper search bound
    log: bool = True  # search log10(value) uniformly (weights spanning decades)
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ParameterError(f"parameter {self.name}: bounds [{self.low}, {self.high}] must be finite, low < high")
        if self.log and self.low <= 0:
            raise ParameterError(f"parameter {self.name}: a log-scale bound must be > 0, got {self.low}")

    def to_search(self, value: np.ndarray) -> np.ndarray:
        return np.log10(value) if self.log else np.asarray(value, dtype=float)

    def from_search(self, value: np.ndarray) -> np.ndarray:
        return 10.0 ** np.asarray(value) if self.log else np.asarray(value, dtype=float)


Factory = Callable[[Mapping[str, np.ndarray], VehicleParams], Controller]


@dataclass(frozen=True)
class SearchSpace:
    """What is tuned: a registered controller (or a factory) and its parameters with bounds.

    ``factory(values, vehicle)`` builds one controller for a whole batch from ``values``, a dict of
    (nsim,) arrays, one entry per simulation; by default
    ``make_controller(controller, vehicle=vehicle, **options, **values)``.
    """

    controller: str
    parameters: tuple[Parameter, ...]
    options: Mapping[str, Any] = field(default_factory=dict)
    factory: Factory | None = None
    note: str = ""  # why these bounds (written into the outputs)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def build(self, values: Mapping[str, np.ndarray], vehicle: VehicleParams) -> Controller:
        if self.factory is not None:
            return self.factory(values, vehicle)
        return make_controller(self.controller, vehicle=vehicle, **dict(self.options), **values)

    def check(self, values: Mapping[str, float]) -> None:
        for p in self.parameters:
            if not (p.low <= values[p.name] <= p.high):
                raise ParameterError(f"{p.name} = {values[p.name]!r}: search range is {p.low:g} to {p.high:g}")
