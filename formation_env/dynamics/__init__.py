"""The three WMR plants and the traction model (docs/physics.md), and the compiled stepper."""

from formation_env.dynamics import kinematic, quantities, rigid, slip, traction

PLANT_NAMES = ("kinematic", "rigid", "slip")

__all__ = ["PLANT_NAMES", "kinematic", "quantities", "rigid", "slip", "traction"]
