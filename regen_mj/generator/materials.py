"""Material constants of the generator model, with where each number comes from.

The paper names no grades. These are stated choices, listed again in docs/generator.md:

- Magnets: sintered NdFeB of a common grade (N35-N38): remanence Br = 1.2 T and recoil
  permeability mu_r = 1.05 (IEC 60404-8-1 class range; typical vendor datasheets give
  Br 1.17-1.26 T, mu_rec 1.03-1.10). Radially magnetised rings are ideal (|Br| uniform, purely
  radial); real ones are segmented.
- Stator iron: low-carbon steel, linear, mu_r = 1000 (the linear part of a 10xx steel B-H curve
  below about 1.5 T) by default; or nonlinear, ``Materials(iron_curve=STEEL_1010)``: the
  "1010 Steel" B-H curve of FEMM 4.2's material library (D. Meeker, FEMM 4.2 matlib.dat, block
  "1010 Steel", 38 points, 0.21 T at 79.6 A/m up to 2.47 T at 3.17e5 A/m), continued beyond its
  last point with slope mu0 (the iron's magnetisation is saturated there).
- Support, shaft, coils, air: mu_r = 1 (aluminium and copper are non-magnetic).
- Copper resistivity 1.72e-8 ohm m at 20 C (IEC 60028 annealed copper), used only for the
  winding-resistance sanity check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

MU0 = 4e-7 * math.pi
"""Vacuum permeability [H/m] (the classical value; the 2019 SI value differs by 1e-10)."""

COPPER_RESISTIVITY = 1.72e-8
"""Annealed copper at 20 C [ohm m] (IEC 60028)."""


@dataclass(frozen=True)
class BHCurve:
    """A soft-iron magnetisation curve B(H), single-valued (no hysteresis): points from (0, 0),
    B and H strictly increasing, interpolated monotonically (PCHIP) as H(B); beyond the last
    point H grows with slope 1/mu0 (saturated magnetisation).

    Gives the reluctivity nu(B) = H/B, d nu / d(B^2) (Newton's tangent) and the energy density
    w(B) = int_0^B H db, all vectorised over arrays of B^2 [T^2].
    """

    b: tuple[float, ...]  # [T]
    h: tuple[float, ...]  # [A/m]
    name: str = ""

    def __post_init__(self) -> None:
        b, h = np.asarray(self.b, dtype=float), np.asarray(self.h, dtype=float)
        if b.ndim != 1 or b.shape != h.shape or b.size < 2 or b[0] != 0 or h[0] != 0:
            raise ParameterError(f"BHCurve {self.name!r}: needs equal lengths >= 2 starting at (0, 0)")
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(h)) and np.all(np.diff(b) > 0)
                and np.all(np.diff(h) > 0)):
            raise ParameterError(f"BHCurve {self.name!r}: B and H must be finite and strictly increasing")

    @staticmethod
    def linear(mu_r: float, b_max: float = 100.0) -> BHCurve:
        """B = mu0 mu_r H up to b_max [T]: the linear material through the nonlinear solver."""
        return BHCurve(b=(0.0, b_max), h=(0.0, b_max / (MU0 * mu_r)), name=f"linear mu_r {mu_r:g}")

    def _spline(self):
        cached = self.__dict__.get("_cache")
        if cached is None:
            from scipy.interpolate import PchipInterpolator

            spline = PchipInterpolator(np.asarray(self.b, dtype=float), np.asarray(self.h, dtype=float))
            cached = (spline, spline.derivative(), spline.antiderivative())
            object.__setattr__(self, "_cache", cached)  # frozen: a private memo, not a field
        return cached

    def h_of_b(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H [A/m], dH/dB [A/(m T)], w = int_0^B H db [J/m^3]) at |B| = b [T]."""
        h, dh, w = self._spline()
        b_last, h_last = float(self.b[-1]), float(self.h[-1])
        inside = b <= b_last
        bi = np.minimum(b, b_last)
        over = np.maximum(b - b_last, 0.0)
        hv = np.where(inside, h(bi), h_last + over / MU0)
        dv = np.where(inside, dh(bi), 1.0 / MU0)
        wv = np.where(inside, w(bi), float(w(b_last)) + h_last * over + over ** 2 / (2 * MU0))
        return hv, dv, wv

    def reluctivity(self, b2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(nu = H/B [m/H], d nu / d(B^2), w(B) [J/m^3]) at B^2 = b2 [T^2]."""
        floor = 1e-9  # [T]: below it the curve is taken as its initial slope
        b = np.sqrt(np.maximum(b2, floor ** 2))
        hv, dv, wv = self.h_of_b(b)
        nu = hv / b
        dnu = (dv * b - hv) / (2 * b ** 3)
        small = b2 <= floor ** 2
        if np.any(small):
            nu = np.where(small, float(self._spline()[1](0.0)), nu)
            dnu = np.where(small, 0.0, dnu)
        return nu, dnu, wv


STEEL_1010 = BHCurve(
    name="1010 steel (FEMM 4.2 matlib)",
    b=(0.0, 0.211862, 0.265665, 0.332377, 0.414377, 0.513811, 0.631899, 0.767784, 0.917018,
       1.070353, 1.214255, 1.334637, 1.422981, 1.480634, 1.517214, 1.544515, 1.571296, 1.602049,
       1.638404, 1.68049, 1.727311, 1.776659, 1.825401, 1.870557, 1.910809, 1.947222, 1.982328,
       2.018252, 2.055398, 2.092545, 2.128095, 2.161612, 2.194644, 2.230339, 2.272386, 2.324282,
       2.389356, 2.471238),
    h=(0.0, 79.577472, 100.182101, 126.121793, 158.77793, 199.889571, 251.646061, 316.80362,
       398.832128, 502.099901, 632.106325, 795.774715, 1001.821011, 1261.217929, 1587.779301,
       1998.89571, 2516.460605, 3168.036204, 3988.321282, 5020.999013, 6321.06325, 7957.747155,
       10018.210114, 12612.179293, 15877.79301, 19988.957103, 25164.606052, 31680.362037,
       39883.212823, 50209.990127, 63210.632497, 79577.471546, 100182.101136, 126121.792926,
       158777.930096, 199889.57103, 251646.060522, 316803.62037),
)
"""FEMM 4.2's "1010 Steel" (matlib.dat, 38 points, B [T] against H [A/m]); initial relative
permeability about 2100, 1.5 T at 1.3 kA/m, 2 T at 28 kA/m."""

IRON_CURVES = {"1010": STEEL_1010}
"""Named B-H curves (`regen-mj generator fem --iron 1010`)."""


@dataclass(frozen=True)
class Materials:
    """Magnetic materials [T], relative permeabilities [-]; ``iron_curve`` None: linear iron."""

    remanence: float = 1.2  # Br of the NdFeB rings [T]
    magnet_mu_r: float = 1.05  # recoil permeability of NdFeB [-]
    iron_mu_r: float = 1000.0  # stator steel, linear [-]; with iron_curve, only the Newton start
    iron_curve: BHCurve | None = None  # nonlinear stator steel (Newton iterations), e.g. STEEL_1010

    def __post_init__(self) -> None:
        for name in ("remanence", "magnet_mu_r", "iron_mu_r"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"Materials.{name} = {value!r}: accepted range is a finite number > 0")
        if self.magnet_mu_r < 1 or self.iron_mu_r < 1:
            raise ParameterError("Materials: relative permeabilities must be >= 1 (no diamagnets)")
        if self.iron_curve is not None and not isinstance(self.iron_curve, BHCurve):
            raise ParameterError(f"Materials.iron_curve = {self.iron_curve!r}: accepted is a BHCurve or None")


AIR_ONLY = Materials(magnet_mu_r=1.0, iron_mu_r=1.0)
"""Every relative permeability 1: the case an analytic ring-current model solves exactly."""
