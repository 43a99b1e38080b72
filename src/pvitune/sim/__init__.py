"""The virtual patient (see docs/sim.md): walking from the reference curves, ankle mechanics, sensors, activities."""

from ..reference import SPEED_BANDS
from .activities import ACTIVITIES
from .patient import VirtualPatient

__all__ = ["ACTIVITIES", "SPEED_BANDS", "VirtualPatient"]
