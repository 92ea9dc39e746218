"""`regen-mj tune` search spaces of the laws in add.py, preview.py and kalman.py (docs/control.md).

`regen_mj.tune.search_space` hands these names here, so the bounds live beside the laws.
"""

from __future__ import annotations

import math

from regen_mj.params import ParameterError, VehicleParams
from regen_mj.tune_space import Parameter, SearchSpace

from .preview import MAX_HORIZON

LQR_WEIGHTS = (
    # As `tune`'s lqr space: two decades either side of the paper's weights.
    Parameter("q1", 3e4, 3e8, unit="weight on SMA^2 [1/(m/s^2)^2]"),
    Parameter("q2", 3e5, 3e9, unit="weight on SWS^2 [1/m^2]"),
    Parameter("q3", 1e9, 1e13, unit="weight on tire deflection^2 [1/m^2]"),
)

# c_min and c_max get disjoint ranges, so every candidate has c_min <= c_max (the laws refuse
# c_min > c_max). c_min up to 500 N s/m: above the ELEMRD's own passive damping the layer
# realises it with the MR part. c_max from 500 N s/m to 1e5 (the MR limit from 13 mm/s: on-off).
C_MIN = Parameter("c_min", 0.0, 500.0, log=False, unit="N s/m")
C_MAX = Parameter("c_max", 500.0, 1.0e5, unit="N s/m")


def search_space(name: str, vehicle: VehicleParams) -> SearchSpace:
    """The search space of ``name`` (one of ``regen_mj.tune.LAW_SPACES``)."""
    if name == "add":
        return SearchSpace("add", (C_MIN, C_MAX), note="c_min 0-500 N s/m linear; c_max 500-1e5 N s/m log10")
    if name == "sh-add":
        return SearchSpace("sh-add", (
            C_MIN, C_MAX,
            Parameter("alpha", 2.0 * math.pi * 0.2, 2.0 * math.pi * 10.0, unit="rad/s"),
        ), note="as add, plus the crossover alpha from 0.2 to 10 Hz (log10)")
    if name == "lqr-preview":
        return SearchSpace("lqr-preview", LQR_WEIGHTS + (
            Parameter("horizon", 0.0, min(0.5, MAX_HORIZON), log=False, unit="s"),
        ), note="the lqr weights' bounds, plus the preview horizon 0-0.5 s (linear); preview_step 1 ms")
    if name == "lqr-kalman":
        return SearchSpace("lqr-kalman", LQR_WEIGHTS,
                           note="the lqr weights' bounds; the filter's design noise at its defaults")
    raise ParameterError(f"controller {name!r}: accepted are add, sh-add, lqr-preview, lqr-kalman")
