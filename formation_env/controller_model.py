"""What the model-based laws are told about the robots, as scenario data (model mismatch).

By default every model-based law (the leader's path following, ``lpsi_io``, ``lpsi_slip``, the
robust outer loop) is handed the plant's own nominal parameters and the true μ under each
robot. A :class:`ControllerModel` makes the model they invert differ from the plant — the
uncertainty paper B's conclusion asks a robust outer loop to compensate — so that an evaluation
set carries the mismatch and every policy meets the same conditions:

- ``mass_scale``, ``inertia_scale``: the model's M and I are the plant's nominal ones times these
  (per-formation mass randomisation, ``Randomization.mass_scale``, is never known to the laws);
- ``mu_scale``: the μ the laws read (``FormationView.mu``) is the true μ under the robot times this;
- ``traction``: the Pacejka shape (B, C, E) the laws assume; None means the plant's.

The truth stays in the measurement buffer (the learners' observations read it); the view's
``mu`` and the buffer that the μ-reading laws get (``observe.told_motion``) carry the told μ.

The plant, the rewards and the learners' observations are unaffected.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from formation_env.field_types import ScenarioError, coerce_fields
from formation_env.params import RobotParams, TractionParams

SCALE_RANGE = (0.05, 20.0)


@dataclass(frozen=True)
class ControllerModel:
    """The model the model-based laws are given, relative to the plant (see the module doc)."""

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    mu_scale: float = 1.0
    traction: TractionParams | None = None

    def __post_init__(self) -> None:
        coerce_fields(self, "ControllerModel")
        low, high = SCALE_RANGE
        for name in ("mass_scale", "inertia_scale", "mu_scale"):
            value = getattr(self, name)
            if not low <= value <= high:
                raise ScenarioError(
                    "ControllerModel", name, value, f"[{low:g}, {high:g}]", range_=True
                )

    @property
    def exact(self) -> bool:
        """True when the laws are told the plant's own parameters."""
        return (self.mass_scale, self.inertia_scale, self.mu_scale) == (1.0, 1.0, 1.0) and (
            self.traction is None
        )

    def robot(self, plant: RobotParams) -> RobotParams:
        """The robot parameters the laws invert (``plant`` itself when they are the same)."""
        if self.mass_scale == 1.0 and self.inertia_scale == 1.0:
            return plant
        return dataclasses.replace(
            plant, mass=plant.mass * self.mass_scale, inertia=plant.inertia * self.inertia_scale
        )

    def traction_of(self, plant: TractionParams) -> TractionParams:
        """The traction shape the laws assume: ``traction``'s B, C, E (a full shape: fields it
        does not give take TractionParams' defaults, not the plant's) with the plant's v_ε (a
        numerical floor of the slip definitions, not a tyre property)."""
        if self.traction is None:
            return plant
        return dataclasses.replace(self.traction, velocity_epsilon=plant.velocity_epsilon)
