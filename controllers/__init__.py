"""Control laws for the ELEMRD suspension; each follows regen_mj.control.Controller."""

from .constant_current import ConstantCurrent
from .passive import PassiveDamper

__all__ = ["ConstantCurrent", "PassiveDamper"]
