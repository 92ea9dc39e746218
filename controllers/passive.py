"""The passive reference suspension: a linear viscous damper F = c v (paper section 5.2)."""

from __future__ import annotations

from typing import Any

import numpy as np

from regen_mj.control import Observation
from regen_mj.params import ParameterError
from regen_mj.plugin.laws import NativeLaw


class PassiveDamper:
    """Ideal linear damper of coefficient ``damping`` [N s/m]; scalar or one per simulation."""

    output = "force"
    native_name = "passive"  # the plugin's law (regen_mj.plugin.laws)

    def __init__(self, damping: float | np.ndarray = 1500.0):
        if isinstance(damping, (bool, np.bool_)) or np.asarray(damping).dtype == bool:
            raise ParameterError(f"damping = {damping!r} N s/m: accepted is a number, not a bool")
        c = np.asarray(damping, dtype=float)
        if not np.all(np.isfinite(c)) or np.any(c < 0):
            raise ParameterError(f"damping = {damping!r} N s/m: accepted range is >= 0 and finite")
        self.damping = c

    def reset(self, nsim: int, dt: float) -> None:
        if self.damping.ndim and self.damping.shape != (nsim,):
            raise ParameterError(f"damping has shape {self.damping.shape}; need a scalar or ({nsim},)")

    def __call__(self, observation: Observation) -> np.ndarray:
        return self.damping * observation.suspension_velocity

    def native_form(self, nsim: int, dt: float) -> NativeLaw:
        """The plugin's passive law for ``nsim`` simulations (operand: the damping)."""
        self.reset(nsim, dt)
        return NativeLaw.of("passive", nsim, (self.damping,))

    def describe(self) -> dict[str, Any]:
        c = self.damping
        return {"controller": "passive", "damping": float(c) if c.ndim == 0 else c.tolist()}
