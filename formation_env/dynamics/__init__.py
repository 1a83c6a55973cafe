"""The three WMR plants of SPEC §1, the traction model of §2, and the compiled stepper."""

from formation_env.dynamics import kinematic, quantities, rigid, slip, traction

PLANT_NAMES = ("kinematic", "rigid", "slip")

__all__ = ["PLANT_NAMES", "kinematic", "quantities", "rigid", "slip", "traction"]
