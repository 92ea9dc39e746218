"""PID on the sprung-mass velocity, realised through the semi-active layer.

The paper gives neither the structure nor the gains of its PID. Ours regulates the body's
absolute vertical velocity zs' to zero, the quantity ride comfort is about (as skyhook does), and
asks the layer for the force

    F_ideal = kp zs' + ki z_I + kd zs''          [N]

* ``kp`` [N s/m]: proportional on zs', a skyhook damper;
* ``ki`` [N/m]: on z_I, the body velocity integrated through a leak, ``z_I' = zs' - z_I / tau_i``:
  a spring to the sky. A pure integral of zs' is the body's absolute height, which follows the
  road's hills; the leak (time constant ``tau_i`` [s], well below the road's slowest content at the
  body mode) keeps the controller from fighting the terrain and keeps z_I bounded on a random-walk
  road;
* ``kd`` [kg]: on the measured body acceleration of the previous step (derivative on measurement,
  an accelerometer, so no differentiation noise): a sky inertance. Because the measurement is one
  step old, the loop it closes alternates with ratio kd / ms per step, so 0 <= kd < ms.

Force on the body is -F, so positive gains oppose the body's motion. Default gains, reasoned on
the paper's car (NSGA-II tunes them later): ``kp = 2 zeta sqrt(Ks ms)`` with zeta = 0.5;
``ki = 0.1 Ks`` and ``kd = 0.1 ms``, whose ratio Ks/ms leaves the body's natural frequency
``sqrt((Ks + ki) / (ms + kd))`` unchanged while adding low-frequency stiffness and inertia to the
body's inertial reference; ``tau_i = 1 / (2 pi 0.2 Hz)``, a decade below the 1.16 Hz body mode.

Observed: zs' and zs'' (body accelerometer), and the suspension deflection and velocity the layer
needs; nothing privileged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from regen_mj.control import Observation
from regen_mj.params import VehicleParams
from regen_mj.semiactive import SemiActiveController, check_parameter

DEFAULT_INTEGRAL_TIME = 1.0 / (2.0 * math.pi * 0.2)  # tau_i [s]


class PID(SemiActiveController):
    """PID on sprung-mass velocity (see module docstring); every gain scalar or (nsim,).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Sets the default gains and the kd bound (sprung mass), and the ELEMRD the layer realises.
    kp : [N s/m], >= 0. Default ``2 * 0.5 * sqrt(Ks ms)``.
    ki : [N/m], >= 0. Default ``0.1 Ks``.
    kd : [kg], 0 <= kd < ms. Default ``0.1 ms``.
    tau_i : [s], > 0. Leak time constant of the integral. Default 1 / (2 pi 0.2 Hz) = 0.796 s.
    saturate, active : see `regen_mj.semiactive.SemiActiveController`.
    """

    name = "pid"
    parameter_names = ("kp", "ki", "kd", "tau_i")
    native_name = "pid"

    def __init__(self, vehicle: VehicleParams | None = None, *, kp: Any = None, ki: Any = None,
                 kd: Any = None, tau_i: Any = DEFAULT_INTEGRAL_TIME, saturate: bool = True,
                 active: bool = False):
        super().__init__(vehicle, saturate=saturate, active=active)
        car = self.vehicle.car
        ms, ks = car.sprung_mass, car.spring_stiffness
        self.kp = check_parameter("kp", 2.0 * 0.5 * math.sqrt(ks * ms) if kp is None else kp, "N s/m")
        self.ki = check_parameter("ki", 0.1 * ks if ki is None else ki, "N/m")
        self.kd = check_parameter("kd", 0.1 * ms if kd is None else kd, "kg (the sprung mass)",
                                  high=ms, high_open=True)
        self.tau_i = check_parameter("tau_i", tau_i, "s", low_open=True)
        self._integral = np.zeros(0)
        self._decay = self._gain = np.zeros(0)

    def _reset_state(self, nsim: int, dt: float) -> None:
        self._integral = np.zeros(nsim)
        # Exact discretisation of z_I' = zs' - z_I / tau_i with zs' held over the step.
        self._decay = np.exp(-dt / self.tau_i)
        self._gain = self.tau_i * (1.0 - self._decay)

    def desired_force(self, observation: Observation) -> np.ndarray:
        velocity = observation.body_velocity
        integral = self._integral
        integral *= self._decay
        integral += self._gain * velocity
        return self.kp * velocity + self.ki * integral + self.kd * observation.body_acceleration

    def native_operands(self) -> tuple[np.ndarray, ...]:
        """kp, ki, kd and the discretised leak exp(-dt / tau_i), tau_i (1 - exp(-dt / tau_i))."""
        return (self.kp, self.ki, self.kd, self._decay, self._gain)
