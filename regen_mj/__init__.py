"""regen-mj: vehicle suspensions with an ELEMRD (energy-regenerative MR damper) in MuJoCo.

Reproduces and extends Wei et al., World Electric Vehicle Journal 2025, 16(8), 455.
"""

from .elemrd import Elemrd
from .model import build_quarter_car
from .params import ElemrdParams, ParameterError, QuarterCarParams, VehicleParams, load_vehicle
from .road import RoadSpec
from .rollout import Rollout, RunConfig, run, run_batch

__all__ = [
    "Elemrd",
    "ElemrdParams",
    "ParameterError",
    "QuarterCarParams",
    "RoadSpec",
    "Rollout",
    "RunConfig",
    "VehicleParams",
    "build_quarter_car",
    "load_vehicle",
    "run",
    "run_batch",
]
__version__ = "0.1.0"
