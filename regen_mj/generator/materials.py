"""Material constants of the generator model, with where each number comes from.

The paper names no grades. These are stated choices, listed again in docs/generator.md:

- Magnets: sintered NdFeB of a common grade (N35-N38): remanence Br = 1.2 T and recoil
  permeability mu_r = 1.05 (IEC 60404-8-1 class range; typical vendor datasheets give
  Br 1.17-1.26 T, mu_rec 1.03-1.10). Radially magnetised rings are ideal (|Br| uniform, purely
  radial); real ones are segmented.
- Stator iron: low-carbon steel, linear, mu_r = 1000 (the linear part of a 10xx steel B-H curve
  below about 1.5 T; saturation is not modelled, see docs/generator.md).
- Support, shaft, coils, air: mu_r = 1 (aluminium and copper are non-magnetic).
- Copper resistivity 1.72e-8 ohm m at 20 C (IEC 60028 annealed copper), used only for the
  winding-resistance sanity check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..params import ParameterError

MU0 = 4e-7 * math.pi
"""Vacuum permeability [H/m] (the classical value; the 2019 SI value differs by 1e-10)."""

COPPER_RESISTIVITY = 1.72e-8
"""Annealed copper at 20 C [ohm m] (IEC 60028)."""


@dataclass(frozen=True)
class Materials:
    """Linear magnetic materials [T], relative permeabilities [-]."""

    remanence: float = 1.2  # Br of the NdFeB rings [T]
    magnet_mu_r: float = 1.05  # recoil permeability of NdFeB [-]
    iron_mu_r: float = 1000.0  # stator steel, linear [-]

    def __post_init__(self) -> None:
        for name in ("remanence", "magnet_mu_r", "iron_mu_r"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"Materials.{name} = {value!r}: accepted range is a finite number > 0")
        if self.magnet_mu_r < 1 or self.iron_mu_r < 1:
            raise ParameterError("Materials: relative permeabilities must be >= 1 (no diamagnets)")


AIR_ONLY = Materials(magnet_mu_r=1.0, iron_mu_r=1.0)
"""Every relative permeability 1: the case an analytic ring-current model solves exactly."""
