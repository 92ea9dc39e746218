"""Control laws for the ELEMRD suspension; each follows regen_mj.control.Controller."""

from .constant_current import ConstantCurrent
from .lqr import LQR, paper_lqr
from .passive import PassiveDamper
from .pid import PID
from .skyhook import Groundhook, Hybrid, Skyhook

__all__ = ["ConstantCurrent", "Groundhook", "Hybrid", "LQR", "PID", "PassiveDamper", "Skyhook",
           "paper_lqr"]
