"""LQR on the paper's quarter car (section 5.1), realised through the semi-active layer.

Cost ``J = int q1 zs''^2 + q2 (zs - zt)^2 + q3 (zt - zr)^2 dt = int Y' Q0 Y dt`` with
``Y = C X + D U`` (`regen_mj.analysis.state_space`), ``Q0 = diag(q1, q2, q3)``, so
``Q = C' Q0 C``, ``R = D' Q0 D``, ``N = C' Q0 D``; the gain is python-control's ``lqr(A, B, Q, R, N)``
and the ideal force ``F_ideal = -K X``. The controller observes the full state
``X = [zs', zt', zs - zt, zt - zr]``, as the paper does; the tire deflection zt - zr is privileged
(a simulator knows it, a car would estimate it).
"""

from __future__ import annotations

import contextlib
import tomllib
import warnings
from importlib import resources
from typing import Any, Iterator

import control
import numpy as np
from threadpoolctl import threadpool_limits

from regen_mj.analysis import state_space
from regen_mj.control import Observation
from regen_mj.params import ParameterError, QuarterCarParams, VehicleParams
from regen_mj.semiactive import SemiActiveController, check_parameter


def weighting_matrices(car: QuarterCarParams, q1: float, q2: float, q3: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q (4, 4), R (1, 1), N (4, 1)) of the paper's cost for Q0 = diag(q1, q2, q3)."""
    ss = state_space(car)
    q0 = np.diag([float(q1), float(q2), float(q3)])
    return ss.C.T @ q0 @ ss.C, ss.D.T @ q0 @ ss.D, ss.C.T @ q0 @ ss.D


@contextlib.contextmanager
def lqr_numerics(what: str, q1: float, q2: float, q3: float) -> Iterator[None]:
    """Turn numpy's floating-point trouble inside the block (weights so large that the cost
    matrices or the Riccati solution overflow: q1 = 1e308) into the one-line ParameterError,
    instead of overflow warnings printed before it."""
    try:
        with np.errstate(all="raise", under="ignore"), warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            yield
    except (ArithmeticError, RuntimeWarning) as exc:
        raise ParameterError(
            f"{what} weights q1={q1!r}, q2={q2!r}, q3={q3!r}: no stabilising gain (the cost matrices "
            f"or the Riccati solution leave the range of double-precision numbers: {exc}); accepted "
            "are finite weights > 0 small enough for the cost matrices Q = C' diag(q1, q2, q3) C "
            "and the gain to be finite") from None


def solve_lqr(what: str, q1: float, q2: float, q3: float, a, b, q, r, n) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """python-control's ``lqr(A, B, Q, R, N)``; ParameterError naming the weights if it fails or
    a matrix or the gain is not finite."""
    weights = f"{what} weights q1={q1!r}, q2={q2!r}, q3={q3!r}"
    if not all(np.all(np.isfinite(m)) for m in (q, r, n)):
        raise ParameterError(f"{weights}: no stabilising gain (the cost matrices overflow); accepted "
                             "are finite weights > 0 small enough for the cost matrices to be finite")
    try:
        k, s, poles = control.lqr(a, b, q, r, n)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ParameterError(f"{weights}: no stabilising gain ({exc})") from None
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(poles))):
        raise ParameterError(f"{weights}: no stabilising gain (the gain is not finite); accepted are "
                             "finite weights > 0 small enough for the gain to be finite")
    return k, s, poles


def lqr_gain(car: QuarterCarParams, q1: float, q2: float, q3: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K (1, 4) [N s/m, N s/m, N/m, N/m], S (4, 4) Riccati solution, closed-loop poles (4,)).

    ``U = F = -K X`` minimises the paper's J. Raises ParameterError if no stabilising solution exists.
    """
    ss = state_space(car)
    with lqr_numerics("LQR", q1, q2, q3):
        q, r, n = weighting_matrices(car, q1, q2, q3)
        k, s, poles = solve_lqr("LQR", q1, q2, q3, ss.A, ss.B, q, r, n)
    poles = np.asarray(poles)
    # A weight set that leaves a mode out of the cost (q2 = 0: the body may float on a cancelled
    # spring at no cost) gives a gain with a pole on the imaginary axis, which python-control
    # returns without complaint.
    if not np.all(poles.real < -1e-9 * np.max(np.abs(poles))):
        raise ParameterError(
            f"LQR weights q1={q1!r}, q2={q2!r}, q3={q3!r}: the closed loop is not asymptotically "
            f"stable (slowest pole {poles.real.max():.3g} 1/s); accepted are weights that penalise "
            "every mode (q1 > 0 and q2 > 0)")
    return np.asarray(k, dtype=float), np.asarray(s, dtype=float), poles


class LQR(SemiActiveController):
    """Full-state LQR (paper section 5.1), each weight a scalar or one per simulation.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The car the gain is designed for and the ELEMRD the layer realises (use the rollout's).
    q1 : float or (nsim,) array
        Weight on sprung-mass acceleration [1/(m/s^2)^2 in J's units], > 0. Default: the paper's.
    q2 : float or (nsim,) array
        Weight on suspension deflection zs - zt [1/m^2], >= 0 (0 is rejected as not
        stabilising). Default: the paper's.
    q3 : float or (nsim,) array
        Weight on tire deflection zt - zr [1/m^2], >= 0. Default: the paper's.
    saturate, active : see `regen_mj.semiactive.SemiActiveController`.

    Attributes
    ----------
    gain : (4, nsim or 1) ndarray
        K per simulation, rows for [zs', zt', zs - zt, zt - zr]; F_ideal = -K X [N].
    """

    name = "lqr"
    parameter_names = ("q1", "q2", "q3")
    native_name = "lqr"

    def __init__(self, vehicle: VehicleParams | None = None, *, q1: Any = None, q2: Any = None,
                 q3: Any = None, saturate: bool = True, active: bool = False):
        super().__init__(vehicle, saturate=saturate, active=active)
        paper = paper_weights()  # an omitted weight is the paper's
        q1, q2, q3 = (paper[k] if q is None else q for k, q in (("q1", q1), ("q2", q2), ("q3", q3)))
        self.q1 = check_parameter("q1", q1, "(LQR weight)", low_open=True)
        self.q2 = check_parameter("q2", q2, "(LQR weight)", low_open=True)  # q2 = 0: lqr_gain's note
        self.q3 = check_parameter("q3", q3, "(LQR weight)")
        shapes = {a.shape for a in (self.q1, self.q2, self.q3) if a.ndim}
        if len(shapes) > 1:
            raise ParameterError(f"q1, q2, q3 have shapes {sorted(shapes)}: per-simulation weights need one length")
        width = shapes.pop()[0] if shapes else None
        q = np.broadcast_arrays(self.q1, self.q2, self.q3)
        flat = np.stack([np.atleast_1d(a) for a in q], axis=1)  # (n, 3)
        gains: dict[tuple[float, float, float], np.ndarray] = {}
        # Threaded OpenBLAS wakes its pool for every tiny LAPACK call: on a busy 2-core machine
        # a 4x4 solve took 56 ms against 3 ms single-threaded (docs/control.md).
        with threadpool_limits(1, user_api="blas"):
            for row in map(tuple, flat.tolist()):
                if row not in gains:  # a population often repeats weights; solve each set once
                    gains[row] = lqr_gain(self.vehicle.car, *row)[0][0]
        gain = np.stack([gains[row] for row in map(tuple, flat.tolist())], axis=1)  # (4, n)
        self.gain = gain if width is not None else gain[:, :1]
        self.gain.setflags(write=False)
        # One contiguous (n,) row per state keeps the per-step products cheap.
        self._k = [np.ascontiguousarray(-row) for row in self.gain]

    def desired_force(self, observation: Observation) -> np.ndarray:
        """F_ideal = -K X [N], (nsim,)."""
        k = self._k
        return (k[0] * observation.body_velocity + k[1] * observation.wheel_velocity
                + k[2] * observation.suspension_deflection + k[3] * observation.tire_deflection)

    def native_operands(self) -> list[np.ndarray]:
        """The -K rows, as `desired_force` uses them."""
        return self._k


def paper_weights() -> dict[str, float]:
    """The paper's published LQR weights (section 5.2), from the shipped preset file."""
    text = resources.files("regen_mj.controllers").joinpath("presets", "lqr-paper.toml").read_text()
    return {k: float(v) for k, v in tomllib.loads(text)["parameters"].items()}


def paper_lqr(vehicle: VehicleParams | None = None, *, saturate: bool = True,
              active: bool = False) -> LQR:
    """`LQR` with the paper's q1 = 3.157e6, q2 = 2.931e7, q3 = 1.118e11 (an input preset).

    Other weights: ``LQR(vehicle, q1=..., q2=..., q3=...)`` (registered as ``lqr``).
    """
    controller = LQR(vehicle, **paper_weights(), saturate=saturate, active=active)
    controller.name = "lqr-paper"
    return controller
