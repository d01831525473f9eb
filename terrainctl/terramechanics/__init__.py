"""Terramechanics of a rigid driven wheel on deformable soil (Wong–Reece / Bekker).

The physics lives once here: the simulator, the estimators and ``diagnose`` all call
``wong_reece`` and ``effects``. Units are SI throughout (Pa, N, m, rad).
"""

from .soils import SOILS, Soil, Wheel, get_soil
from .wong_reece import WheelState, forward, solve_entry_angle, wheel_forces

__all__ = ["SOILS", "Soil", "Wheel", "get_soil", "WheelState", "forward",
           "solve_entry_angle", "wheel_forces"]
