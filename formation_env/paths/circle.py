"""The ``circle`` path, all in closed form."""

from __future__ import annotations

import math

import numpy as np

from .base import Path, PathQuery, Reference, check_bool, check_real, wrap_angle


class CirclePath(Path):
    """Circle of ``radius`` about (center_x, center_y), starting at (center_x + radius, center_y).

    Counterclockwise: lateral = R - |p - c| (left of travel is inside), curvature +1/R.
    Clockwise: lateral = |p - c| - R, curvature -1/R. The arc length runs from the start in the
    direction of travel and wraps to [0, 2 pi R). The centre itself maps to the angle-0 point.
    """

    name = "circle"
    description = "circle of radius R about (center_x, center_y), starting at angle 0"
    closed = True

    def __init__(
        self,
        center_x: float = 0.0,
        center_y: float = 0.0,
        radius: float = 5.0,
        counterclockwise: bool = True,
        reference_speed: float = 1.0,
    ) -> None:
        """Arguments: centre (m), ``radius`` (m, > 0), direction of travel, ``reference_speed``
        (m/s, > 0)."""
        super().__init__(
            center_x=check_real(self.name, "center_x", center_x),
            center_y=check_real(self.name, "center_y", center_y),
            radius=check_real(self.name, "radius", radius, 0.0, 1e5, low_open=True),
            counterclockwise=check_bool(self.name, "counterclockwise", counterclockwise),
            reference_speed=check_real(
                self.name, "reference_speed", reference_speed, 0.0, 100.0, low_open=True
            ),
        )
        self._center = np.array([self._kwargs["center_x"], self._kwargs["center_y"]])
        self._radius = self._kwargs["radius"]
        self._sign = 1.0 if self._kwargs["counterclockwise"] else -1.0
        self.length = 2.0 * math.pi * self._radius

    def _on_circle(self, angle: np.ndarray) -> np.ndarray:
        return self._center + self._radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1)

    def _query_flat(self, points: np.ndarray, segment: np.ndarray | None) -> PathQuery:
        relative = points - self._center
        distance = np.hypot(relative[:, 0], relative[:, 1])
        angle = np.arctan2(relative[:, 1], relative[:, 0])
        # Arc length in the direction of travel from the start (angle 0), wrapped to [0, 2 pi R).
        travelled = np.mod(self._sign * angle, 2.0 * np.pi)
        return PathQuery(
            lateral=self._sign * (self._radius - distance),
            heading=wrap_angle(angle + self._sign * 0.5 * np.pi),
            curvature=np.full(distance.shape, self._sign / self._radius),
            arc_length=np.minimum(self._radius * travelled, np.nextafter(self.length, 0.0)),
            segment=np.zeros(distance.shape, dtype=np.int64),
            closest=self._on_circle(angle),
        )

    def _reference_flat(self, times: np.ndarray) -> Reference:
        speed = self._kwargs["reference_speed"]
        angle = self._sign * speed * times / self._radius
        points = self._on_circle(angle)
        return Reference(
            x=points[:, 0],
            y=points[:, 1],
            heading=wrap_angle(angle + self._sign * 0.5 * np.pi),
            speed=np.full(times.shape, speed),
            turn_rate=np.full(times.shape, self._sign * speed / self._radius),
        )

    def _sample(self, num: int, length: float | None) -> np.ndarray:
        travelled = np.linspace(0.0, self.length if length is None else length, num)
        return self._on_circle(self._sign * travelled / self._radius)
