"""What the robots' sensors get wrong and how late their commands act, as scenario data.

Every policy — a scripted baseline or a learner — reads the formation through the same view,
so noise written into the scenario reaches all of them alike and an evaluation set carries it
(the env options ``observation_noise``/``action_delay`` act on the learners' vectors only).
:class:`SensorNoise` holds the standard deviations of Gaussian, per-step independent errors on
what each robot measures of ITSELF (a follower reads its direct leader's broadcast, which
carries the leader's own errors):

- ``position`` (m, per axis) and ``heading`` (rad): localisation;
- ``ground_speed`` (m/s, per world axis): the velocity of the slip plant's centre of mass
  (optical flow or GNSS Doppler);
- ``gyro`` (rad/s): the slip plant's yaw rate; the turn acceleration is the difference of two
  readings, so it carries √2·gyro/control_dt;
- ``encoder`` (rad/s): the wheel speeds of the dynamic plants (on the no-slip plant the body's
  speed and turn rate follow from them);
- ``accelerometer`` (m/s², per axis): the look-ahead point's acceleration.

The l-ψ errors, the look-ahead points and their velocities are computed from the noisy state,
so they are consistent with it. Rewards, d_P and the episode-end rules read the truth.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from formation_env.field_types import ScenarioError, coerce_fields

NOISE_LIMIT = 1e3


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the robots' measurement errors (see the module doc); all zero:
    exact sensors."""

    position: float = 0.0
    heading: float = 0.0
    ground_speed: float = 0.0
    gyro: float = 0.0
    encoder: float = 0.0
    accelerometer: float = 0.0

    def __post_init__(self) -> None:
        coerce_fields(self, "SensorNoise")
        for f in fields(self):
            value = getattr(self, f.name)
            if not 0.0 <= value < NOISE_LIMIT:
                raise ScenarioError(
                    "SensorNoise", f.name, value, f"[0, {NOISE_LIMIT:g})", range_=True
                )

    @property
    def active(self) -> bool:
        """True when any sensor is noisy."""
        return any(getattr(self, f.name) > 0.0 for f in fields(self))

    def state_std(self, plant: str) -> np.ndarray:
        """(8,) the error's standard deviation on each field of the plant's state (the
        simulator's layout: kinematic (x, y, φ), no-slip (x, y, φ, ω1, ω2), slip (x, y, φ,
        ẋ, ẏ, φ̇, ω1, ω2)); unused fields 0."""
        pose = [self.position, self.position, self.heading]
        rest = {
            "kinematic": [],
            "rigid": [self.encoder, self.encoder],
            "slip": [self.ground_speed, self.ground_speed, self.gyro, self.encoder, self.encoder],
        }[plant]
        row = pose + rest
        return np.array(row + [0.0] * (8 - len(row)))


NOISE_LEVELS = {
    "none": SensorNoise(),
    "low": SensorNoise(
        position=0.01,
        heading=0.005,
        ground_speed=0.02,
        gyro=0.005,
        encoder=0.05,
        accelerometer=0.05,
    ),  # fmt: skip
    "high": SensorNoise(
        position=0.05, heading=0.02, ground_speed=0.05, gyro=0.02, encoder=0.2, accelerometer=0.2
    ),  # fmt: skip
}
"""Named sensor suites: "low" (motion capture or RTK-GNSS with a good IMU and encoders),
"high" (consumer GNSS or visual odometry with a MEMS IMU). Per-step standard deviations at
the control rate."""
