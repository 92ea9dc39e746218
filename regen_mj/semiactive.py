"""The semi-active layer: a desired strut force becomes an ELEMRD coil current (paper section 5.1).

The ELEMRD force is ``F = F0 + Fa + Fe + Fc`` (`regen_mj.elemrd`). Only the MR yield part
``Fa = C1(I) tanh(v / v_eps)`` can be commanded; the viscous ``F0 = C0 v``, the generator's
``Fe = ke(x)^2 / (Ra + R0) v`` and the cogging ``Fc(x)`` follow from the state. So a controller that
wants a total force ``F_ideal`` [N] asks the MR part for

    Fa_ideal = F_ideal - F0 - Fe - Fc                      (paper eq. 40)

and the layer realises it only where the MR damper can: dissipatively, ``Fa_ideal v > 0``, and up
to the yield force at the current limit, ``|Fa_ideal| <= C1(I_max) |tanh(v / v_eps)|``. Otherwise
the adjustable force is zero (not dissipative) or the limit (``saturate=True``, the default) or
zero (``saturate=False``, a literal reading of "realised only within the MR limit").

Sign: with our (and the paper's) convention ``ms zs'' = -Ks (zs - zt) - F`` a damper dissipates
when ``F v >= 0``. The paper's printed switching rule keeps F_ideal when ``Fa_ideal v < 0``; that
would ask the MR damper for a force against the sense of its own yield force, which it cannot
produce. The realisable case is ``Fa_ideal v > 0`` (docs/control.md).

The yield force is realised through the regularised sign the ELEMRD law uses: the layer asks for
``C1 = Fa_ideal / tanh(v / v_eps)``, so the force the engine applies is exactly the asked one (up
to rounding) whenever it is realisable, including in the pre-yield zone ``|v| < v_eps``. The current
is then the exact inverse of the piecewise-linear C1(I) table (`Elemrd.current_for_yield_force`).

With damper dynamics (coil inductance, driver, MR fluid lag, winding inductance; `regen_mj.elemrd`)
the current is only the *command*: the layer asks for the current whose steady yield force realises
the demand, and the coil current and yield force follow it with their lags, so the applied force
then differs from the demand while they settle. F0 + Fe + Fc is the ELEMRD law itself
(`passive_force`), not a copy of it.

Guarantees, for any state and demand: ``0 <= I <= I_max`` and, with the Bingham MR law,
``Fa v >= 0`` (with any lag too: the yield force stays >= 0). With the Bouc-Wen option
(``mr_model = "bouc-wen"``) Fa = y w keeps its sign after a velocity reversal until w crosses
zero, so Fa v < 0 for part of each stroke: it dissipates per cycle, not at every instant
(docs/elemrd.md, "MR hysteresis: Bouc-Wen"); the layer's model stays Bingham.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .control import Observation
from .elemrd import Elemrd
from .params import ElemrdParams, ParameterError, VehicleParams, default_vehicle
from .plugin.laws import NativeLaw


class SemiActiveLayer:
    """Desired total ELEMRD force -> coil current, vectorised over simulations.

    Parameters
    ----------
    params : ElemrdParams, optional
        The ELEMRD the engine simulates (same load resistance, or Fe is subtracted wrongly);
        default: the default vehicle's (`regen_mj.params.default_vehicle`).
    saturate : bool
        Dissipative demands beyond the MR limit get the limit (True) or zero adjustable force (False).
    """

    def __init__(self, params: ElemrdParams | None = None, *, saturate: bool = True):
        self.elemrd = Elemrd(params or default_vehicle().elemrd)
        self.params = self.elemrd.params
        self.saturate = bool(saturate)
        forces, currents = self.elemrd.yield_force_table, self.elemrd.yield_current
        # The inverse table of Elemrd.current_for_yield_force, built once (np.interp needs strictly
        # increasing x, so repeated forces, e.g. C1 = 0 at two currents, keep the smallest current).
        keep = np.concatenate(([True], np.diff(forces) > 0))
        self._inverse_force, self._inverse_current = forces[keep], currents[keep]
        self.max_yield_force = float(self.elemrd.yield_force(self.params.max_current))  # C1(I_max) [N]
        self._max_yield_force = np.float64(self.max_yield_force)
        self._inv_sign_velocity = np.float64(1.0 / self.params.sign_velocity)
        self._buffers: dict[tuple[int, ...], tuple[np.ndarray, ...]] = {}

    def passive_force(self, deflection: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """F0 + Fe + Fc [N]: the ELEMRD law (`Elemrd.force`) at zero yield force; shapes broadcast.

        Fe is taken at the generator current without winding inductance, ke(x) v / (Ra + R0):
        a controller sees no generator current, and with inductance the applied Fe lags this by
        tau_g = L_g / (Ra + R0) (a few ms), as the yield force lags the current asked for."""
        return self.elemrd.force(deflection, velocity, 0.0)

    def yield_force(self, desired_force: np.ndarray, deflection: np.ndarray,
                    velocity: np.ndarray) -> np.ndarray:
        """C1 [N] (>= 0, <= C1(I_max)) that realises ``desired_force`` [N] as far as it can.

        All arrays (nsim,) or broadcastable: ``deflection`` x = zs - zt [m], ``velocity`` v [m/s].
        The result is a buffer the next call overwrites (`current` returns a fresh array).
        """
        shape = np.shape(velocity)
        if np.shape(desired_force) != shape or np.shape(deflection) != shape:
            shape = np.broadcast_shapes(np.shape(desired_force), np.shape(deflection), shape)
        buf = self._buffers.get(shape)
        if buf is None:  # one set per batch width: no allocation in the per-step path
            buf = self._buffers[shape] = (np.empty(shape), np.empty(shape), np.empty(shape),
                                          np.empty(shape, dtype=bool))
        c1, a, t, ok = buf
        np.subtract(desired_force, self.passive_force(deflection, velocity), out=a)  # Fa_ideal = F - F0 - Fe - Fc
        np.multiply(velocity, self._inv_sign_velocity, out=t)
        np.tanh(t, out=t)  # the sense and pre-yield share of the MR force, as the engine applies it
        # Dissipative where Fa_ideal and tanh(v / v_eps) agree; there C1 = Fa_ideal / tanh > 0.
        # Elsewhere (including v = 0) no adjustable force.
        np.multiply(a, t, out=c1)
        np.greater(c1, 0.0, out=ok)
        c1.fill(0.0)
        np.divide(a, t, out=c1, where=ok)
        if self.saturate:
            np.minimum(c1, self._max_yield_force, out=c1)
        else:
            np.copyto(c1, 0.0, where=c1 > self._max_yield_force)
        return c1

    def current(self, desired_force: np.ndarray, deflection: np.ndarray,
                velocity: np.ndarray) -> np.ndarray:
        """Coil current I [A], in [0, I_max], that realises ``desired_force`` [N]; shapes as above."""
        return self.current_for_yield_force(self.yield_force(desired_force, deflection, velocity))

    def current_for_yield_force(self, yield_force: np.ndarray) -> np.ndarray:
        """Inverse of C1(I) [A] (same as `Elemrd.current_for_yield_force`, table prebuilt)."""
        return np.interp(yield_force, self._inverse_force, self._inverse_current)


# -- the part every semi-active law shares ---------------------------------------------------------
def check_parameter(name: str, value: Any, unit: str, *, low: float = 0.0, high: float = math.inf,
                    low_open: bool = False, high_open: bool = False) -> np.ndarray:
    """A controller parameter as a float array (shape () or (nsim,)); ParameterError if out of range.

    The accepted range is ``low <= value <= high`` (strict where ``*_open``); one line names the
    value and the range.
    """
    lo_sym, hi_sym = ("<" if low_open else "<="), ("<" if high_open else "<=")
    bounds = f"{low:g} {lo_sym} {name}" + ("" if math.isinf(high) else f" {hi_sym} {high:g}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r}: accepted is a number or a 1-D array, {bounds} {unit}") from None
    ok = array.ndim <= 1 and array.size > 0 and np.all(np.isfinite(array))
    if ok:
        ok = bool(np.all(array > low if low_open else array >= low)
                  and np.all(array < high if high_open else array <= high))
    if not ok:
        shown = value if array.ndim == 0 or array.size <= 4 else f"array of shape {array.shape}"
        raise ParameterError(f"{name} = {shown!r}: accepted range is {bounds} {unit} (finite; scalar or 1-D)")
    array.setflags(write=False)
    return array


def _jsonable(array: np.ndarray) -> float | list[float]:
    return float(array) if array.ndim == 0 else array.tolist()


class SemiActiveController:
    """Base of the semi-active laws: a desired force per step, realised through `SemiActiveLayer`.

    Subclasses set ``name``, store their numeric parameters with `check_parameter` and list their
    names in ``parameter_names``, and implement ``desired_force(observation) -> (nsim,)`` [N].
    With ``active=True`` the law's desired force is applied as is (``output = "force"``, an ideal
    actuator, no ELEMRD): the reference against which clipping is measured.
    """

    name = "semi-active"
    parameter_names: tuple[str, ...] = ()
    # The ELEMRD plugin's law that computes the same desired force (`regen_mj.plugin.laws`), or
    # None where the law runs in Python only; a subclass that sets it implements `native_operands`.
    # An ideal active instance has none (no ELEMRD).
    native_name: str | None = None

    def __init__(self, vehicle: VehicleParams | None = None, *, saturate: bool = True,
                 active: bool = False):
        if vehicle is not None and not isinstance(vehicle, VehicleParams):
            raise ParameterError(f"vehicle = {vehicle!r}: accepted is a regen_mj.params.VehicleParams")
        self.vehicle = vehicle or default_vehicle()
        self.active = bool(active)
        if self.active:
            self.native_name = None
        self.output = "force" if self.active else "current"
        self.layer = SemiActiveLayer(self.vehicle.elemrd, saturate=saturate)
        self.nsim = 0
        self.dt = 0.0

    # -- to implement --------------------------------------------------------------------------
    def desired_force(self, observation: Observation) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _reset_state(self, nsim: int, dt: float) -> None:
        """Clear internal state (integrators) for a new run; default: none."""

    def native_operands(self) -> Sequence[Any]:
        """The plugin law's operands after `reset` (scalars or (nsim,) arrays, elemrd.c's order),
        the numbers `desired_force` itself uses, so both compute with the same operands."""
        raise NotImplementedError(f"{type(self).__name__} names native law {self.native_name!r} "
                                  "but gives no native_operands")

    # -- protocol ------------------------------------------------------------------------------
    def native_form(self, nsim: int, dt: float) -> NativeLaw:
        """This law in the plugin for ``nsim`` simulations at step ``dt`` [s] (resets it first)."""
        name = self.native_name
        if name is None:
            raise ParameterError(f"controller {self.name!r}{' (active)' if self.active else ''} has no native law")
        self.reset(nsim, dt)
        return NativeLaw.of(name, nsim, self.native_operands(), saturate=self.layer.saturate)

    def parameters(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.parameter_names}

    def reset(self, nsim: int, dt: float) -> None:
        for name, value in self.parameters().items():
            if value.ndim and value.shape != (nsim,):
                raise ParameterError(f"{name} has shape {value.shape}; need a scalar or ({nsim},)")
        self.nsim, self.dt = nsim, dt
        self._reset_state(nsim, dt)

    def __call__(self, observation: Observation) -> np.ndarray:
        force = self.desired_force(observation)
        if self.active:
            return force
        return self.layer.current(force, observation.suspension_deflection,
                                  observation.suspension_velocity)

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"controller": self.name}
        out.update({name: _jsonable(value) for name, value in self.parameters().items()})
        if self.active:
            out["active"] = True
        if not self.layer.saturate:
            out["saturate"] = False
        return out
