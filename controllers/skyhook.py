"""The skyhook family: clipped continuous skyhook, groundhook and hybrid through the semi-active layer.

Each law asks for the force of an ideal damper to an inertial reference and the layer realises it
only where the ELEMRD can (dissipative, within the MR limit), with the ELEMRD's passive parts
(C0 v, Fe, Fc) subtracted first (`regen_mj.semiactive`):

* skyhook (Karnopp): ``F = c_sky zs'``: a damper from the body to the sky. Force on the body is
  ``-F`` (``ms zs'' = ... - F``), so it opposes the body's absolute velocity.
* groundhook: ``F = -c_ground zt'``: a damper from the wheel to the ground (force on the wheel
  is ``+F``), for tire load and wheel hop.
* hybrid: ``F = c_sky zs' - c_ground zt'``: both references at once (Ahmadian's hybrid with the
  blend folded into the two coefficients, so the optimiser gets no redundant parameter).

Observed: body velocity zs' and wheel velocity zt' (integrated accelerometers), and the
suspension deflection and velocity the layer needs; nothing privileged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from regen_mj.control import Observation
from regen_mj.params import VehicleParams
from regen_mj.semiactive import SemiActiveController, check_parameter

DEFAULT_SKY_DAMPING = 2500.0
"""[N s/m]: about 0.48 of the body mode's critical damping 2 sqrt(Ks ms) = 5231 N s/m (paper car);
the ELEMRD's MR part tops out at C1(I_max) = 1334 N, which this reaches at a body velocity of 0.5 m/s."""

DEFAULT_GROUND_DAMPING = 2500.0
"""[N s/m]: about 0.4 of the wheel-hop mode's critical damping 2 sqrt((Ks + Kt) mt) = 5919 N s/m."""


class Skyhook(SemiActiveController):
    """Clipped skyhook: desired force ``c_sky zs'`` [N]; ``c_sky`` [N s/m] scalar or (nsim,)."""

    name = "skyhook"
    parameter_names = ("c_sky",)
    native_name = "skyhook"

    def __init__(self, vehicle: VehicleParams | None = None, *, c_sky: Any = DEFAULT_SKY_DAMPING,
                 saturate: bool = True, active: bool = False):
        super().__init__(vehicle, saturate=saturate, active=active)
        self.c_sky = check_parameter("c_sky", c_sky, "N s/m")

    def desired_force(self, observation: Observation) -> np.ndarray:
        return self.c_sky * observation.body_velocity

    def native_operands(self) -> tuple[np.ndarray]:
        return (self.c_sky,)


class Groundhook(SemiActiveController):
    """Clipped groundhook: desired force ``-c_ground zt'`` [N]; ``c_ground`` [N s/m] scalar or (nsim,)."""

    name = "groundhook"
    parameter_names = ("c_ground",)
    native_name = "groundhook"

    def __init__(self, vehicle: VehicleParams | None = None, *, c_ground: Any = DEFAULT_GROUND_DAMPING,
                 saturate: bool = True, active: bool = False):
        super().__init__(vehicle, saturate=saturate, active=active)
        self.c_ground = check_parameter("c_ground", c_ground, "N s/m")

    def desired_force(self, observation: Observation) -> np.ndarray:
        return -self.c_ground * observation.wheel_velocity

    def native_operands(self) -> tuple[np.ndarray]:
        return (self.c_ground,)


class Hybrid(SemiActiveController):
    """Clipped hybrid: desired force ``c_sky zs' - c_ground zt'`` [N]; both [N s/m], scalar or (nsim,)."""

    name = "hybrid"
    parameter_names = ("c_sky", "c_ground")
    native_name = "hybrid"

    def __init__(self, vehicle: VehicleParams | None = None, *, c_sky: Any = DEFAULT_SKY_DAMPING,
                 c_ground: Any = 0.5 * DEFAULT_GROUND_DAMPING, saturate: bool = True,
                 active: bool = False):
        super().__init__(vehicle, saturate=saturate, active=active)
        self.c_sky = check_parameter("c_sky", c_sky, "N s/m")
        self.c_ground = check_parameter("c_ground", c_ground, "N s/m")

    def desired_force(self, observation: Observation) -> np.ndarray:
        return self.c_sky * observation.body_velocity - self.c_ground * observation.wheel_velocity

    def native_operands(self) -> tuple[np.ndarray, np.ndarray]:
        return (self.c_sky, self.c_ground)
