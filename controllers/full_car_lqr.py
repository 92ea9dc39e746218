"""Full-car LQR: one gain for all four ELEMRDs from the linearised MuJoCo full car.

Model: `regen_mj.full_car.linearise` (``mjd_transitionFD`` of the compiled car at static
equilibrium), x = [qpos (7), qvel (7)], ``x' = A x + B F + Br zr``. The cost is the paper's
quarter-car cost summed over the corners, ``J = int sum_c q1 a_c^2 + q2 s_c^2 + q3 d_c^2 dt`` with
a_c the body acceleration above corner c, s_c its suspension deflection and d_c its tire
deflection, all measured from the static equilibrium over the current road heights (so a
constant road offset asks for no force). With those outputs written ``y = Cy x~ + Dy F``,
``Q = Cy' Q0 Cy``, ``R = Dy' Q0 Dy``, ``N = Cy' Q0 Dy`` and python-control's ``lqr(A, B, Q, R, N)``
gives ``F_ideal = -K x~``, realised through the same semi-active layer as every quarter-car law.
The controller reads the whole state and the road under the four patches (privileged, as the
paper's quarter-car LQR reads zt - zr).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from regen_mj.full_car import FullCarParams, build_full_car, corner_map, default_full_car, linearise
from regen_mj.params import ParameterError, VehicleParams
from regen_mj.semiactive import SemiActiveController, check_parameter

from .lqr import solve_lqr, lqr_numerics, paper_weights

WARP_FORCE_WEIGHT = 1.0
"""Weight of the warp force pattern in R, relative to the quarter car's q1 / ms^2 (see
full_car_lqr_gain)."""

PAPER_WEIGHTS = paper_weights()
"""The paper's quarter-car weights (section 5.2), applied per corner."""


def full_car_lqr_gain(params: FullCarParams, q1: float, q2: float, q3: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K (4, 14), G (7, 4), closed-loop poles (14,)).

    ``F_ideal = -K [qpos - G zr, qvel]``: G maps the four road heights to the static equilibrium
    positions over them. Raises ParameterError if no stabilising gain exists."""
    fcm = build_full_car(params)
    lin = linearise(fcm)
    nv = fcm.model.nv
    a, b, br = lin.A, lin.B, lin.Br
    # Static equilibrium over road heights zr: 0 = A_qq p + Br_q zr.
    g = -np.linalg.solve(a[nv:, :nv], br[nv:])
    e = corner_map(params)  # (4, 3)
    ib, isq = fcm.body_qpos, fcm.suspension_qpos
    select_body = np.zeros((3, 2 * nv))
    select_body[np.arange(3), ib] = 1.0
    select_susp = np.zeros((4, 2 * nv))
    select_susp[np.arange(4), isq] = 1.0
    acc_rows = a[nv:][fcm.body_dof]  # d(body qacc)/dx, (3, 14)
    cy = np.vstack([e @ acc_rows, select_susp, e @ select_body - select_susp])
    dy = np.vstack([e @ b[nv:][fcm.body_dof], np.zeros((8, 4))])
    with lqr_numerics("full-car LQR", q1, q2, q3):
        q0 = np.diag([q1] * 4 + [q2] * 4 + [q3] * 4)
        q, r, n = cy.T @ q0 @ cy, dy.T @ q0 @ dy, cy.T @ q0 @ dy
        q, r = 0.5 * (q + q.T), 0.5 * (r + r.T)  # exact symmetry, lost in rounding
        # The four forces move the 3-DOF body only in three patterns: the warp pattern (+ - - +)
        # accelerates no body point, so R has rank 3. The warp pattern gets the weight it would have
        # if the body were four point masses (q1 / ms^2, the quarter car's R), so warp forces are not
        # free (a free warp force gave gains of 5e5 N/m that the semi-active layer cannot realise).
        ms = float(np.min(params.corner_sprung_mass))
        warp = np.array([1.0, -1.0, -1.0, 1.0]) / 2.0
        r = r + WARP_FORCE_WEIGHT * q1 / ms**2 * np.outer(warp, warp)
        k, _, poles = solve_lqr("full-car LQR", q1, q2, q3, a, b, q, r, n)
    return np.asarray(k, dtype=float), g, np.asarray(poles)


class FullCarLQR(SemiActiveController):
    """Full-state full-car LQR through the semi-active layer; reads a `FullCarObservation`.

    Parameters
    ----------
    params : FullCarParams, optional
        The car the gain is designed for (use the rollout's).
    q1, q2, q3 : float
        Per-corner weights on body acceleration, suspension deflection and tire deflection, as in
        the quarter-car `controllers.lqr.LQR` (default: the paper's).
    saturate, active : see `regen_mj.semiactive.SemiActiveController`.
    """

    name = "full-car-lqr"
    parameter_names = ("q1", "q2", "q3")

    def __init__(self, params: FullCarParams | None = None, *, q1: float = PAPER_WEIGHTS["q1"],
                 q2: float = PAPER_WEIGHTS["q2"], q3: float = PAPER_WEIGHTS["q3"],
                 saturate: bool = True, active: bool = False):
        params = params or default_full_car()
        if not isinstance(params, FullCarParams):
            raise ParameterError(f"params = {params!r}: accepted is a regen_mj.full_car.FullCarParams")
        super().__init__(VehicleParams(elemrd=params.elemrd), saturate=saturate, active=active)
        self.params = params
        self.q1 = check_parameter("q1", q1, "(LQR weight)", low_open=True)
        self.q2 = check_parameter("q2", q2, "(LQR weight)")
        self.q3 = check_parameter("q3", q3, "(LQR weight)")
        if self.q1.ndim or self.q2.ndim or self.q3.ndim:
            raise ParameterError("full-car LQR weights: accepted are scalars (one gain for the car)")
        self.gain, self.road_map, self.poles = full_car_lqr_gain(params, float(q1), float(q2), float(q3))
        self.gain.setflags(write=False)
        self._neg_gain = -self.gain
        self._out = np.zeros(0)

    def _reset_state(self, nsim: int, dt: float) -> None:
        self._out = np.zeros(nsim)

    def reset(self, nsim: int, dt: float) -> None:
        # The parameters are scalars, so the base check on per-simulation shapes does not apply.
        if nsim % 4:
            raise ParameterError(f"full-car LQR: {nsim} struts is not a whole number of cars")
        self.nsim, self.dt = nsim, dt
        self._reset_state(nsim, dt)

    def desired_force(self, observation: Any) -> np.ndarray:
        """F_ideal = -K [qpos - G zr, qvel] per car, corner-major (4 nsim,) [N].

        Sums are accumulated term by term in a fixed order (a matrix product or a numpy reduction
        may order its additions by the batch width), so single and batched runs stay bit-identical."""
        try:
            qpos, qvel, ncar = observation.qpos, observation.qvel, observation.nsim
        except AttributeError:
            raise ParameterError("full-car LQR needs a FullCarObservation (run it with run_full_car)") from None
        zr = observation.road_height.reshape(4, ncar)
        g = self.road_map
        deviation = qpos.T - g[:, 0:1] * zr[0]  # (nq, ncar): qpos - G zr
        for c in range(1, 4):
            deviation = deviation - g[:, c:c + 1] * zr[c]
        k = self._neg_gain
        nq = deviation.shape[0]
        total = k[:, 0:1] * deviation[0]  # (4, ncar)
        for j in range(1, nq):
            total = total + k[:, j:j + 1] * deviation[j]
        for j in range(qvel.shape[1]):
            total = total + k[:, nq + j:nq + j + 1] * qvel[:, j]
        self._out.reshape(4, ncar)[:] = total
        return self._out

    def describe(self) -> dict[str, Any]:
        out = super().describe()
        out["model"] = "full_car"
        return out
