"""The ELEMRD at a fixed MR excitation current (the bench's operating points, and a baseline)."""

from __future__ import annotations

from typing import Any

import numpy as np

from regen_mj.control import Observation
from regen_mj.params import ElemrdParams, ParameterError
from regen_mj.plugin.laws import NativeLaw


class ConstantCurrent:
    """Hold the coil current at ``current`` [A] (scalar or one per simulation)."""

    output = "current"
    native_name = "constant"  # the plugin's law (regen_mj.plugin.laws)

    def __init__(self, current: float | np.ndarray = 0.0, max_current: float | None = None):
        limit = ElemrdParams().max_current if max_current is None else max_current
        if isinstance(current, (bool, np.bool_)) or np.asarray(current).dtype == bool:
            raise ParameterError(f"current = {current!r} A: accepted is a number, not a bool")
        i = np.asarray(current, dtype=float)
        if not np.all(np.isfinite(i)) or np.any(i < 0) or np.any(i > limit):
            raise ParameterError(f"current = {current!r} A: accepted range is 0 to {limit} A")
        self.current = i
        self._out: np.ndarray | None = None

    def reset(self, nsim: int, dt: float) -> None:
        if self.current.ndim and self.current.shape != (nsim,):
            raise ParameterError(f"current has shape {self.current.shape}; need a scalar or ({nsim},)")
        self._out = np.broadcast_to(self.current, (nsim,)).copy()

    def __call__(self, observation: Observation) -> np.ndarray:
        return self._out

    def native_form(self, nsim: int, dt: float) -> NativeLaw:
        """The plugin's constant law for ``nsim`` simulations (operand: the current)."""
        self.reset(nsim, dt)
        return NativeLaw.of("constant", nsim, (self.current,))

    def describe(self) -> dict[str, Any]:
        i = self.current
        return {"controller": "constant-current", "current": float(i) if i.ndim == 0 else i.tolist()}
