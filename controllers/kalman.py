"""Observer-based LQR: a steady-state Kalman filter on what a car measures feeds the paper's LQR.

The paper's LQR (`controllers.lqr`) feeds back X = [zs', zt', zs - zt, zt - zr], whose tire
deflection zt - zr no car measures. `KalmanLQR` estimates X from the three signals a car has:

    y = [zs'', zt'', zs - zt] = C X + D F + noise      body and wheel accelerometers [m/s^2],
                                                        suspension deflection sensor [m]

with ``C = [A_1; A_2; e_3]``, ``D = [B_1; B_2; 0]`` (rows of `regen_mj.analysis.state_space`), and
feeds ``F_ideal = -K X_hat`` through the semi-active layer. The road enters as process noise: its
velocity zr' is white with intensity ``road_intensity`` q_t [m^2/s] (`RoadSpec.velocity_noise_intensity`;
default class C at 20 m/s), so over a step dt the tire deflection takes an unknown kick of
variance q_t dt.

The filter's model is the engine's own discretisation of the linear quarter car, semi-implicit
Euler at the run's dt (MuJoCo's "Euler": v+ = v + dt a(X, F), positions + dt v+), so on the
linear car with exact measurements the filter's model is the plant's, to rounding:

    X_{k+1} = Phi X_k + Gamma F_k + E (zr_{k+1} - zr_k),    E = [0, 0, 0, -1]'.

Timing: at step k the engine's accelerations are those of step k - 1 (`Observation.body_acceleration`
and ``wheel_acceleration``), so the filter updates the estimate of X_{k-1} with
y_{k-1} = [zs''_{k-1}, zt''_{k-1}, x_{k-1}] and the force F_{k-1} the layer realised (its passive
parts plus the commanded MR force at the measured state, as the layer computes them), then
predicts X_{k|k-1}, which the gain uses. The gain is the steady-state one: with W = q_t dt E E'
and V = diag(sigma_a^2, sigma_a^2, sigma_x^2), P solves the filter DARE
``P = Phi P Phi' - Phi P C' (C P C' + V)^-1 C P Phi' + W`` (scipy's `solve_discrete_are`) and
``L = P C' (C P C' + V)^-1`` (posterior update ``X_{k|k} = X_{k|k-1} + L (y_k - C X_{k|k-1} - D F_k)``).

``accel_noise`` and ``deflection_noise`` are the filter's design values (the sensor noise it
expects); the noise actually added is a sensor option (`regen_mj.sensors`), so the two can differ.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from regen_mj.analysis import state_space
from regen_mj.control import Observation
from regen_mj.params import ParameterError, QuarterCarParams, VehicleParams
from regen_mj.road import RoadSpec
from regen_mj.semiactive import SemiActiveController, check_parameter

from .lqr import lqr_gain, paper_weights

DEFAULT_ACCEL_NOISE = 0.05
"""sigma_a [m/s^2]: an automotive MEMS accelerometer's noise over a 1 kHz band is about 0.01-0.05."""

DEFAULT_DEFLECTION_NOISE = 5.0e-4
"""sigma_x [m]: a ride-height sensor with 1-2 mm resolution (quantisation of 1.7 mm is 0.5 mm RMS)."""

DEFAULT_ROAD_SPEED = 20.0  # [m/s] of the default road intensity (class C)


def default_road_intensity() -> float:
    """q_t [m^2/s] of ISO class C at 20 m/s (`RoadSpec.velocity_noise_intensity`)."""
    return RoadSpec(road_class="C").velocity_noise_intensity(DEFAULT_ROAD_SPEED)


def euler_model(car: QuarterCarParams, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi (4, 4), Gamma (4,), E (4,)) of semi-implicit Euler on X = [zs', zt', zs - zt, zt - zr]."""
    ss = state_space(car)
    a, b = np.asarray(ss.A), np.asarray(ss.B)[:, 0]
    acc_x, acc_f = a[:2], b[:2]  # accelerations (zs'', zt'') = acc_x X + acc_f F
    rate = np.array([[1.0, -1.0], [0.0, 1.0]])  # (x', d') = rate (zs', zt') (+ road)
    phi = np.zeros((4, 4))
    phi[:2] = np.eye(4)[:2] + dt * acc_x  # v+ = v + dt a
    phi[2:] = np.eye(4)[2:] + dt * rate @ phi[:2]  # p+ = p + dt rate v+
    gamma = np.concatenate([dt * acc_f, dt * dt * rate @ acc_f])
    return phi, gamma, np.array([0.0, 0.0, 0.0, -1.0])


def measurement_model(car: QuarterCarParams) -> tuple[np.ndarray, np.ndarray]:
    """(C (3, 4), D (3,)) of y = [zs'', zt'', zs - zt] = C X + D F."""
    ss = state_space(car)
    a, b = np.asarray(ss.A), np.asarray(ss.B)[:, 0]
    return np.vstack([a[:2], [0.0, 0.0, 1.0, 0.0]]), np.array([b[0], b[1], 0.0])


def kalman_gain(car: QuarterCarParams, dt: float, accel_noise: float, deflection_noise: float,
                road_intensity: float) -> tuple[np.ndarray, np.ndarray]:
    """(L (4, 3) posterior gain, P (4, 4) prior covariance) of the steady-state filter (module docstring)."""
    phi, _, e = euler_model(car, dt)
    c, _ = measurement_model(car)
    w = road_intensity * dt * np.outer(e, e)
    v = np.diag([accel_noise**2, accel_noise**2, deflection_noise**2])
    try:
        p = scipy.linalg.solve_discrete_are(phi.T, c.T, w, v)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ParameterError(f"Kalman filter: no steady-state gain for accel_noise={accel_noise!r}, "
                             f"deflection_noise={deflection_noise!r}, road_intensity={road_intensity!r} ({exc})") from None
    p = 0.5 * (p + p.T)
    gain = np.linalg.solve(c @ p @ c.T + v, c @ p).T  # P C' (C P C' + V)^-1
    return gain, p


class KalmanObserver:
    """The steady-state filter of the module docstring for nsim cars, one estimate column each.

    Per step: ``estimate(observation) -> (4, nsim)`` X_{k|k-1} from the measurements of step k - 1,
    then ``applied(force)`` with the force the strut applies at step k [N]."""

    def __init__(self, car: QuarterCarParams, accel_noise: float, deflection_noise: float,
                 road_intensity: float):
        self.car = car
        self.accel_noise, self.deflection_noise = accel_noise, deflection_noise
        self.road_intensity = road_intensity
        self._dt: float | None = None

    def reset(self, nsim: int, dt: float) -> None:
        if self._dt != dt:
            with threadpool_limits(1, user_api="blas"):
                self.filter_gain, self.covariance = kalman_gain(self.car, dt, self.accel_noise,
                                                         self.deflection_noise, self.road_intensity)
            phi, gamma, _ = euler_model(self.car, dt)
            c, d = measurement_model(self.car)
            # X_{k+1|k} = Phi (I - L C) X_{k|k-1} + Phi L y_k + (Gamma - Phi L D) F_k, as one
            # (4, 8) matrix on z = [X_{k|k-1}; y_k; F_k].
            posterior = np.eye(4) - self.filter_gain @ c
            self._step = np.hstack([phi @ posterior, phi @ self.filter_gain, (gamma - phi @ self.filter_gain @ d)[:, None]])
            self._columns = [np.ascontiguousarray(self._step[:, j:j + 1]) for j in range(8)]  # (4, 1) each
            self._dt = dt
        self._z = np.zeros((8, nsim))  # [X_{k|k-1}; y_k; F_k]
        self._estimate = self._z[:4]
        self._started = False

    def estimate(self, observation: Observation) -> np.ndarray:
        """X_{k|k-1} (4, nsim): the prediction from the measurements of the previous step."""
        z = self._z
        if observation.wheel_acceleration is None:
            raise ParameterError("the Kalman filter needs the wheel accelerometer "
                                 "(Observation.wheel_acceleration), which the quarter car's Python loop gives "
                                 "(regen_mj.run or run_batch; the full car does not)")
        if not self._started:  # the engine starts at rest at static equilibrium: X = 0 but x
            z[:4] = 0.0
            z[2] = observation.suspension_deflection
            self._started = True
        else:
            z[4] = observation.body_acceleration  # of step k - 1
            z[5] = observation.wheel_acceleration
            # z[6] holds x_{k-1} and z[7] F_{k-1} (set last step). Added term by term in a fixed
            # order (a numpy reduction orders its additions by the batch width), so single and
            # batched runs stay bit-identical.
            m = self._columns
            total = m[0] * z[0]
            for j in range(1, 8):
                total = total + m[j] * z[j]
            self._estimate[:] = total
        z[6] = observation.suspension_deflection  # y's deflection for the next update
        return self._estimate

    def applied(self, force: np.ndarray) -> None:
        """Record F_k [N], the strut force of this step (the next update's known input)."""
        self._z[7] = force


class KalmanLQR(SemiActiveController):
    """LQR on a Kalman estimate of the state (module docstring) through the semi-active layer.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The car the gain and the filter are designed for, and the ELEMRD the layer realises.
    q1, q2, q3 : float or (nsim,) array
        The LQR weights (`controllers.lqr.LQR`; default: the paper's).
    accel_noise : float
        sigma_a [m/s^2] > 0 the filter assumes for both accelerometers. Default 0.05.
    deflection_noise : float
        sigma_x [m] > 0 the filter assumes for the deflection sensor. Default 0.5 mm.
    road_intensity : float
        q_t [m^2/s] > 0 of the road velocity the filter assumes. Default: class C at 20 m/s.
    saturate, active : see `regen_mj.semiactive.SemiActiveController`.
    """

    name = "lqr-kalman"
    parameter_names = ("q1", "q2", "q3")

    def __init__(self, vehicle: VehicleParams | None = None, *, q1: Any = None, q2: Any = None,
                 q3: Any = None, accel_noise: float = DEFAULT_ACCEL_NOISE,
                 deflection_noise: float = DEFAULT_DEFLECTION_NOISE,
                 road_intensity: float | None = None, saturate: bool = True, active: bool = False):
        super().__init__(vehicle, saturate=saturate, active=active)
        if not active and self.vehicle.elemrd.mr_model != "bingham":
            # The filter's known input is the applied force as the Bingham law gives it; a Bouc-Wen
            # force keeps its sign after a reversal (up to about 2 y off), biasing the estimate.
            raise ParameterError(
                f"lqr-kalman with mr_model = {self.vehicle.elemrd.mr_model!r}: the filter models the "
                "applied force with the Bingham law; accepted is mr_model 'bingham' (or active=True)")
        paper = paper_weights()
        q1, q2, q3 = (paper[k] if q is None else q for k, q in (("q1", q1), ("q2", q2), ("q3", q3)))
        self.q1 = check_parameter("q1", q1, "(LQR weight)", low_open=True)
        self.q2 = check_parameter("q2", q2, "(LQR weight)", low_open=True)
        self.q3 = check_parameter("q3", q3, "(LQR weight)")
        noise = {}
        for key, value, unit in (("accel_noise", accel_noise, "m/s^2"),
                                 ("deflection_noise", deflection_noise, "m"),
                                 ("road_intensity", default_road_intensity() if road_intensity is None
                                  else road_intensity, "m^2/s")):
            checked = check_parameter(key, value, unit, low_open=True)
            if checked.ndim:
                raise ParameterError(f"{key}: accepted is one number for all simulations")
            noise[key] = float(checked)
        self.accel_noise, self.deflection_noise = noise["accel_noise"], noise["deflection_noise"]
        self.road_intensity = noise["road_intensity"]
        shapes = {a.shape for a in (self.q1, self.q2, self.q3) if a.ndim}
        if len(shapes) > 1:
            raise ParameterError(f"q1, q2, q3 have shapes {sorted(shapes)}: per-simulation weights need one length")
        width = shapes.pop()[0] if shapes else None
        flat = np.stack([np.atleast_1d(a) for a in np.broadcast_arrays(self.q1, self.q2, self.q3)], axis=1)
        gains: dict[tuple[float, float, float], np.ndarray] = {}
        with threadpool_limits(1, user_api="blas"):
            for row in map(tuple, flat.tolist()):
                if row not in gains:
                    gains[row] = lqr_gain(self.vehicle.car, *row)[0][0]
        gain = np.stack([gains[row] for row in map(tuple, flat.tolist())], axis=1)
        self.state_gain = gain if width is not None else gain[:, :1]
        self.state_gain.setflags(write=False)
        self._k = [np.ascontiguousarray(-row) for row in self.state_gain]
        self.observer = KalmanObserver(self.vehicle.car, self.accel_noise, self.deflection_noise,
                                       self.road_intensity)
        self._applied = np.zeros(0)

    def _reset_state(self, nsim: int, dt: float) -> None:
        self.observer.reset(nsim, dt)
        self._applied = np.zeros(nsim)

    def desired_force(self, observation: Observation) -> np.ndarray:
        """F_ideal = -K X_hat [N], (nsim,)."""
        x = self.observer.estimate(observation)
        k = self._k
        return k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3]

    def __call__(self, observation: Observation) -> np.ndarray:
        force = self.desired_force(observation)
        if self.active:
            self.observer.applied(force)
            return force
        deflection, velocity = observation.suspension_deflection, observation.suspension_velocity
        layer = self.layer
        yield_force = layer.yield_force(force, deflection, velocity)
        # The force the strut will apply, as the layer reckons it at the measured state.
        np.multiply(yield_force, np.tanh(velocity / layer.params.sign_velocity), out=self._applied)
        self._applied += layer.passive_force(deflection, velocity)
        self.observer.applied(self._applied)
        return layer.current_for_yield_force(yield_force)

    def describe(self) -> dict[str, Any]:
        out = super().describe()
        out.update(accel_noise=self.accel_noise, deflection_noise=self.deflection_noise,
                   road_intensity=self.road_intensity)
        return out
