"""Paths made of straight lines: ``straight`` and paper B's ``l_shape`` (docs/paths.md).

Both are polylines whose first segment extends backward without end and whose last segment
extends forward without end. Segment k starts at vertex k, runs along the unit direction
T_k and has arc length s_k at its start (s_0 = 0 at vertex 0).
"""

from __future__ import annotations

import math

import numpy as np

from .base import Path, PathQuery, Reference, check_real, wrap_angle


class PolylinePath(Path):
    """Straight segments through ``vertices`` (K+1, 2): K segments, both ends unbounded."""

    def _set_vertices(self, vertices: np.ndarray) -> None:
        vertices = np.asarray(vertices, dtype=float)
        chords = np.diff(vertices, axis=0)
        lengths = np.hypot(chords[:, 0], chords[:, 1])
        self._starts = vertices[:-1]
        self._directions = chords / lengths[:, None]
        self._segment_lengths = lengths  # the last one only fixes the direction
        self._offsets = np.concatenate(([0.0], np.cumsum(lengths[:-1])))
        self._headings = wrap_angle(np.arctan2(self._directions[:, 1], self._directions[:, 0]))
        self.num_segments = len(lengths)

    def _along(self, points: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """(n,) signed distance along each point's segment from its start (m)."""
        relative = points - self._starts[segment]
        return np.einsum("ij,ij->i", relative, self._directions[segment])

    def _nearest_segment(self, points: np.ndarray) -> np.ndarray:
        """(n,) index of the segment whose piece (ray or finite segment) is nearest.

        On a tie the later segment wins exactly when the projection onto the earlier one has
        passed its end, the same rule as ``advance`` (e.g. beyond and below the L's corner).
        """
        count = self.num_segments
        relative = points[:, None, :] - self._starts[None]  # (n, K, 2)
        along = np.einsum("ikj,kj->ik", relative, self._directions)
        low = np.full(count, -np.inf)
        low[1:] = 0.0
        high = self._segment_lengths.copy()
        high[-1] = np.inf
        clipped = np.clip(along, low, high)
        offset = relative - clipped[..., None] * self._directions[None]
        distance = np.hypot(offset[..., 0], offset[..., 1])
        best = np.zeros(points.shape[0], dtype=np.int64)
        rows = np.arange(points.shape[0])
        for k in range(1, count):
            best_distance = distance[rows, best]
            passed = along[rows, best] > self._segment_lengths[best]
            tie = np.abs(distance[:, k] - best_distance) <= 1e-12 * (1.0 + best_distance)
            better = (distance[:, k] < best_distance) & ~tie
            best = np.where(better | (tie & passed), k, best)
        return best

    def _query_flat(self, points: np.ndarray, segment: np.ndarray | None) -> PathQuery:
        if segment is None:
            segment = self._nearest_segment(points) if self.num_segments > 1 else None
        if segment is None:
            segment = np.zeros(points.shape[0], dtype=np.int64)
        direction = self._directions[segment]
        relative = points - self._starts[segment]
        along = np.einsum("ij,ij->i", relative, direction)
        lateral = direction[:, 0] * relative[:, 1] - direction[:, 1] * relative[:, 0]
        return PathQuery(
            lateral=lateral,
            heading=self._headings[segment],
            curvature=np.zeros_like(lateral),
            arc_length=self._offsets[segment] + along,
            segment=segment,
            closest=self._starts[segment] + along[:, None] * direction,
        )

    def _advance_flat(self, points: np.ndarray, segment: np.ndarray) -> np.ndarray:
        passed = self._along(points, segment) > self._segment_lengths[segment]
        return np.minimum(segment + passed, self.num_segments - 1)

    def _point_at(self, arc_length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (n, 2) and segment indices (n,) at arc lengths (n,) from the start (m)."""
        # A point exactly at a vertex still belongs to the segment ending there (the switch rule
        # takes the next segment only once the end has been passed).
        segment = np.clip(np.searchsorted(self._offsets, arc_length, side="left") - 1, 0, None)
        along = arc_length - self._offsets[segment]
        return self._starts[segment] + along[:, None] * self._directions[segment], segment

    def _reference_flat(self, times: np.ndarray) -> Reference:
        speed = self._kwargs["reference_speed"]
        points, segment = self._point_at(speed * times)
        return Reference(
            x=points[:, 0],
            y=points[:, 1],
            heading=self._headings[segment],
            speed=np.full(times.shape, speed),
            turn_rate=np.zeros(times.shape),
        )

    def _sample(self, num: int, length: float | None) -> np.ndarray:
        return self._point_at(np.linspace(0.0, self._default_sample_length(length), num))[0]

    def _default_sample_length(self, length: float | None) -> float:
        return 20.0 if length is None else length


class StraightPath(PolylinePath):
    """The infinite line through (x0, y0) along ``heading``; arc length 0 at (x0, y0)."""

    name = "straight"
    description = "infinite straight line through (x0, y0) along heading"

    def __init__(
        self,
        x0: float = 0.0,
        y0: float = 0.0,
        heading: float = 0.0,
        reference_speed: float = 1.0,
    ) -> None:
        """Arguments: start point x0, y0 (m), direction ``heading`` (rad, any finite value),
        ``reference_speed`` (m/s, > 0) of ``reference(t)``."""
        super().__init__(
            x0=check_real(self.name, "x0", x0),
            y0=check_real(self.name, "y0", y0),
            heading=check_real(self.name, "heading", heading),
            reference_speed=check_real(
                self.name, "reference_speed", reference_speed, 0.0, 100.0, low_open=True
            ),
        )
        start = np.array([self._kwargs["x0"], self._kwargs["y0"]])
        angle = self._kwargs["heading"]
        self._set_vertices(np.stack([start, start + [np.cos(angle), np.sin(angle)]]))


class LShapePath(PolylinePath):
    """Paper B's L: y = 0 in +x up to (corner, 0), then x = corner in +y (docs/paths.md).

    Segment 0 is the line y = 0 (arc length s = x), segment 1 the line x = corner
    (s = corner + y). The switch rule: 0 -> 1 once the point's x has passed ``corner``.
    ``turn_angle`` generalises the corner (the training family's "L with a random corner
    angle"): segment 1 leaves (corner, 0) along heading ``turn_angle`` (left positive);
    the default π/2 is paper B's L.
    """

    name = "l_shape"
    description = "paper B's L: y = 0 in +x to (corner, 0), then turn by turn_angle (pi/2)"

    def __init__(
        self, corner: float = 10.0, reference_speed: float = 2.5, turn_angle: float = math.pi / 2
    ) -> None:
        """Arguments: ``corner`` x of the corner (m, > 0), ``reference_speed`` (m/s, > 0),
        ``turn_angle`` heading of the second segment (rad, in [-3π/4, 3π/4], not 0)."""
        super().__init__(
            corner=check_real(self.name, "corner", corner, 0.0, 1e4, low_open=True),
            reference_speed=check_real(
                self.name, "reference_speed", reference_speed, 0.0, 100.0, low_open=True
            ),
            turn_angle=check_real(self.name, "turn_angle", turn_angle, -2.36, 2.36),
        )
        if self._kwargs["turn_angle"] == 0.0:
            raise ValueError(f"{self.name}.turn_angle = 0.0 is not allowed (no corner)")
        corner, angle = self._kwargs["corner"], self._kwargs["turn_angle"]
        end = [corner + corner * math.cos(angle), corner * math.sin(angle)]
        if angle == math.pi / 2:  # paper B's L, exactly
            end = [corner, corner]
        self._set_vertices(np.array([[0.0, 0.0], [corner, 0.0], end]))

    def _default_sample_length(self, length: float | None) -> float:
        # Segment 1 is sampled as long as segment 0.
        return 2.0 * self._kwargs["corner"] if length is None else length
