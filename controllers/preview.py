"""Preview LQR: the paper's LQR plus the optimal feed-forward of the road ahead, clipped by the layer.

The quarter car ``X' = A X + B F + G zr'`` (`regen_mj.analysis.state_space`, X = [zs', zt', zs - zt,
zt - zr]) with the paper's cost ``J = int X'QX + F'RF + 2 X'NF dt`` (`controllers.lqr`). If the
road velocity zr' is known over the next ``horizon`` T seconds and nothing is known beyond
(taken as zero), the optimal force is (Bender 1968; Hac, "Optimal linear preview control of
active vehicle suspension", Vehicle System Dynamics 21, 1992)

    F = -K X - R^-1 B' r(t),     r(t) = int_0^T exp(Ac' s) P G zr'(t + s) ds,

with K and P the LQR gain and Riccati solution and ``Ac = A - B K``: r is the costate's
road-driven part, ``r' = -Ac' r - P G zr'`` with ``r(t + T) = 0``. With T = 0 this is the LQR.

The road ahead is read at ``s_i = i h``, i = 0..n (h = ``preview_step``, n = round(T / h)), and is
taken linear between those points. The engine's road is linear between its samples, so this is
exact when the points fall on samples (the default road grid has spacing u dt: h a multiple of dt
puts them there); otherwise it averages the road over each interval. Then zr' is constant on each
interval and

    F_preview = -sum_i a_i (zr(t + s_{i+1}) - zr(t + s_i)),
    a_i = R^-1 B' exp(Ac' s_i) [int_0^h exp(Ac' tau) dtau] P G / h         [N/m],

which the law applies as weights on the n + 1 heights (``weights``; they sum to zero, so a
constant road offset asks for no force). The road is privileged: read from
`regen_mj.control.Observation.road_ahead`, which the python quarter-car engine provides.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from regen_mj.analysis import state_space
from regen_mj.control import Observation
from regen_mj.params import ParameterError, QuarterCarParams, VehicleParams
from regen_mj.semiactive import SemiActiveController, check_parameter

from .lqr import lqr_gain, paper_weights

DEFAULT_HORIZON = 0.25
"""T [s]: the preview kernel first decays with the closed loop's wheel-hop poles (-11.8 1/s on the
paper car), to about 1/10 of its peak by 0.2 s (-6 % at 0.25 s); its tail beyond that follows the
body mode (-1.2 1/s: -1.9 % at 0.5 s), which this horizon drops; 0.25 s is 5 m of road at 20 m/s."""

DEFAULT_PREVIEW_STEP = 1.0e-3
"""h [s]: 1 ms, 88 samples a wheel-hop period (11.4 Hz)."""

MAX_HORIZON = 2.0  # [s]: the kernel is below 1e-3 of its peak by then


def preview_weights(car: QuarterCarParams, q1: float, q2: float, q3: float, horizon: float,
                    step: float) -> np.ndarray:
    """The n + 1 weights c_i [N/m] of ``F_preview = sum_i c_i zr(t + i h)`` (module docstring);
    n = round(horizon / step); an empty horizon gives one zero weight."""
    n = int(round(horizon / step))
    if n == 0:
        return np.zeros(1)
    k, p, _ = lqr_gain(car, q1, q2, q3)
    ss = state_space(car)
    a, b, g = np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.G)
    r = q1 / car.sprung_mass**2  # R = D' Q0 D (controllers.lqr.weighting_matrices)
    act = (a - b @ k).T
    # One matrix exponential gives exp(Ac' h) and int_0^h exp(Ac' tau) dtau (Van Loan).
    block = np.zeros((8, 8))
    block[:4, :4], block[:4, 4:] = act, np.eye(4)
    e = scipy.linalg.expm(block * step)
    shift, integral = e[:4, :4], e[:4, 4:]
    vector = integral @ p @ g[:, 0]  # int_{s_i}^{s_i + h} exp(Ac' s) ds P G for i = 0
    a_i = np.empty(n)
    row = b[:, 0] / (r * step)
    for i in range(n):
        a_i[i] = row @ vector
        vector = shift @ vector
    weights = np.zeros(n + 1)
    weights[:n] += a_i  # -a_i (z_{i+1} - z_i): +a_i on z_i, -a_i on z_{i+1}
    weights[1:] -= a_i
    return weights


class PreviewLQR(SemiActiveController):
    """Preview LQR (module docstring) through the semi-active layer.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The car the gains are designed for and the ELEMRD the layer realises.
    q1, q2, q3 : float or (nsim,) array
        The LQR weights (`controllers.lqr.LQR`; default: the paper's).
    horizon : float or (nsim,) array
        Preview T [s], 0 <= T <= 2 (0: the LQR itself, bit for bit). Default 0.25 s.
    preview_step : float
        h [s], the spacing of the preview points, 1e-4 <= h <= 0.05. Default 1 ms.
    saturate, active : see `regen_mj.semiactive.SemiActiveController`.

    Attributes
    ----------
    state_gain : (4, nsim or 1) ndarray, the LQR gain K per simulation (as `LQR.gain`; another
        name, so nothing takes this law for the linear LQR).
    weights : (nsim or 1, n_max + 1) ndarray, the preview weights c_i [N/m] per simulation (zeros
        beyond a simulation's own horizon).
    """

    name = "lqr-preview"
    parameter_names = ("q1", "q2", "q3", "horizon")

    def __init__(self, vehicle: VehicleParams | None = None, *, q1: Any = None, q2: Any = None,
                 q3: Any = None, horizon: Any = DEFAULT_HORIZON,
                 preview_step: float = DEFAULT_PREVIEW_STEP, saturate: bool = True,
                 active: bool = False):
        super().__init__(vehicle, saturate=saturate, active=active)
        paper = paper_weights()
        q1, q2, q3 = (paper[k] if q is None else q for k, q in (("q1", q1), ("q2", q2), ("q3", q3)))
        self.q1 = check_parameter("q1", q1, "(LQR weight)", low_open=True)
        self.q2 = check_parameter("q2", q2, "(LQR weight)", low_open=True)
        self.q3 = check_parameter("q3", q3, "(LQR weight)")
        self.horizon = check_parameter("horizon", horizon, "s", high=MAX_HORIZON)
        step = check_parameter("preview_step", preview_step, "s", low=1e-4, high=0.05)
        if step.ndim:
            raise ParameterError("preview_step: accepted is one number for all simulations")
        self.preview_step = float(step)
        arrays = (self.q1, self.q2, self.q3, self.horizon)
        shapes = {x.shape for x in arrays if x.ndim}
        if len(shapes) > 1:
            raise ParameterError(f"q1, q2, q3, horizon have shapes {sorted(shapes)}: per-simulation "
                                 "values need one length")
        width = shapes.pop()[0] if shapes else None
        flat = np.stack([np.atleast_1d(x) for x in np.broadcast_arrays(*arrays)], axis=1)  # (n, 4)
        gains: dict[tuple[float, ...], np.ndarray] = {}
        weights: dict[tuple[float, ...], np.ndarray] = {}
        with threadpool_limits(1, user_api="blas"):  # see controllers.lqr.LQR
            for row in map(tuple, flat.tolist()):
                if row[:3] not in gains:
                    gains[row[:3]] = lqr_gain(self.vehicle.car, *row[:3])[0][0]
                if row not in weights:
                    weights[row] = preview_weights(self.vehicle.car, *row, self.preview_step)
        rows = [tuple(r) for r in flat.tolist()]
        gain = np.stack([gains[r[:3]] for r in rows], axis=1)  # (4, n)
        npoints = max(len(w) for w in weights.values())
        table = np.zeros((len(rows), npoints))
        for i, r in enumerate(rows):
            table[i, :len(weights[r])] = weights[r]
        self.state_gain = gain if width is not None else gain[:, :1]
        self.weights = table if width is not None else table[:1]
        self.state_gain.setflags(write=False)
        self.weights.setflags(write=False)
        self._k = [np.ascontiguousarray(-row) for row in self.state_gain]  # as LQR: one (n,) row a state
        self._offsets = np.arange(npoints) * self.preview_step  # [s] ahead
        self._previewing = npoints > 1

    def desired_force(self, observation: Observation) -> np.ndarray:
        """F_ideal = -K X + sum_i c_i zr(t + i h) [N], (nsim,)."""
        k = self._k
        force = (k[0] * observation.body_velocity + k[1] * observation.wheel_velocity
                 + k[2] * observation.suspension_deflection + k[3] * observation.tire_deflection)
        if not self._previewing:  # T = 0: the LQR's force, untouched
            return force
        road = observation.road_ahead
        if road is None:
            raise ParameterError("lqr-preview needs the road ahead, which the quarter car's Python loop "
                                 "shows (regen_mj.run or run_batch; the full car and the tasks do not)")
        heights = road.heights(observation.time, road.speed * self._offsets)  # (nsim, n + 1)
        # A per-row reduction: each simulation's sum is independent of the batch width.
        return force + np.sum(heights * self.weights, axis=1)

    def describe(self) -> dict[str, Any]:
        out = super().describe()
        out["preview_step"] = self.preview_step
        return out
