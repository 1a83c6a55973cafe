"""The scripted leader's path frame, compiled: one numba call per step for the whole batch.

With a family of paths (``Randomization.paths``), :meth:`PathPool.query` runs one numpy query
per path in use, and at a few formations per path its fixed cost (a spline query is ~100 small
numpy calls) dominated the whole training loop. :class:`CompiledFrame` stacks the family's
polylines (``l_shape``, ``straight``) and cubic splines (``random_spline``) into padded arrays and
answers, for every formation on its own path, the segment-switching rule and (lateral, heading,
curvature) at the closest point — what the path-following leader reads — in one compiled loop.

Same definitions as the numpy queries (docs/paths.md): polylines answer on the given segment's
line after the switch rule; splines take the nearest of the path's own search samples, polish it
by bracketed Newton on d/du |r(u) − p|² = 0 and let the end rays win where nearer. The numpy
query also polishes "rival" samples on far stretches of the curve whose sampled distance is
within the sampling error; this kernel does not, so the two can differ only for points almost
equidistant from two stretches of the same spline (tested to agree to 1e-9 near the paths).
:meth:`PathPool.frame` uses this kernel for every polyline/spline pool, a single path too
(first for families; since the compiled control step also for one path, where the numpy query
alone cost ~5x the physics of a batch-1 step).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from .base import Path
from .lines import PolylinePath
from .spline import RandomSplinePath

POLYLINE, SPLINE = 0, 1
NEWTON_STEPS = 30


def supports(paths: Sequence[Path]) -> bool:
    """True when every path of the family has a compiled frame."""
    return all(isinstance(p, PolylinePath | RandomSplinePath) for p in paths)


class CompiledFrame:
    """Stacked arrays of a path family; :meth:`frame` is the compiled query."""

    def __init__(self, paths: Sequence[Path]) -> None:
        if not supports(paths):
            names = sorted({p.name for p in paths})
            raise ValueError(f"CompiledFrame supports polylines and random_spline, got {names}")
        count = len(paths)
        self.kinds = np.array(
            [POLYLINE if isinstance(p, PolylinePath) else SPLINE for p in paths], dtype=np.int64
        )
        lines = [p for p in paths if isinstance(p, PolylinePath)]
        splines = [p for p in paths if isinstance(p, RandomSplinePath)]
        segments = max([p.num_segments for p in lines], default=1)
        knots = max([p.knots.size for p in splines], default=2)
        samples = max([p._sample_u.size for p in splines], default=1)
        self.num = np.zeros((count, 2), dtype=np.int64)  # segments or (knots, samples)
        self.starts = np.zeros((count, segments, 2))
        self.directions = np.zeros((count, segments, 2))
        self.lengths = np.zeros((count, segments))
        self.headings = np.zeros((count, segments))
        self.knots = np.full((count, knots), np.inf)
        self.coefficients = np.zeros((count, max(knots - 1, 1), 2, 4))
        self.sample_u = np.zeros((count, samples))
        self.sample_xy = np.zeros((count, samples, 2))
        self.ends = np.zeros((count, 2, 2, 2))  # (path, end, anchor|direction, xy)
        for k, path in enumerate(paths):
            if isinstance(path, PolylinePath):
                n = path.num_segments
                self.num[k, 0] = n
                self.starts[k, :n] = path._starts
                self.directions[k, :n] = path._directions
                self.lengths[k, :n] = path._segment_lengths
                self.headings[k, :n] = path._headings
            else:
                n, s = path.knots.size, path._sample_u.size
                self.num[k] = n, s
                self.knots[k, :n] = path.knots
                for axis in range(2):
                    for power in range(4):
                        self.coefficients[k, : n - 1, axis, power] = path._axis_coefficients[axis][
                            power
                        ]
                self.sample_u[k, :s] = path._sample_u
                self.sample_xy[k, :s] = path._sample_points
                for end, (anchor, direction) in enumerate(path._ends):
                    self.ends[k, end, 0], self.ends[k, end, 1] = anchor, direction

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """The stacked arrays in the order :func:`_frame` takes them after the outputs (for
        compiled callers of ``_frame``: baselines/fused_step.py)."""
        return (self.kinds, self.num, self.starts, self.directions, self.lengths,
                self.headings, self.knots, self.coefficients, self.sample_u, self.sample_xy,
                self.ends)  # fmt: skip

    def frame(
        self, points: np.ndarray, segment: np.ndarray, index: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(segment after the switch rule, lateral, heading, curvature), each (B,), for the
        points (B, 2) of formations following paths ``index`` (B,) on ``segment`` (B,)."""
        points = np.ascontiguousarray(points, dtype=float)
        out_segment = np.asarray(segment, dtype=np.int64).copy()
        lateral, heading, curvature = (np.empty(points.shape[0]) for _ in range(3))
        index = np.asarray(index, dtype=np.int64)
        _frame(points, index, out_segment, lateral, heading, curvature, *self.arrays)
        return out_segment, lateral, heading, curvature


@numba.njit(cache=True)
def _spline_at(knots, coefficients, n, u):
    """(x, y, dx, dy, ddx, ddy) of the cubic spline at parameter u (pieces clamped)."""
    low, high = 0, n - 2
    while low < high:  # last piece whose knot is <= u
        middle = (low + high + 1) // 2
        if knots[middle] <= u:
            low = middle
        else:
            high = middle - 1
    t = u - knots[low]
    out = np.empty(6)
    for axis in range(2):
        a, b, c, d = coefficients[low, axis]
        out[axis] = a + t * (b + t * (c + t * d))
        out[2 + axis] = b + t * (2.0 * c + 3.0 * t * d)
        out[4 + axis] = 2.0 * c + 6.0 * t * d
    return out


@numba.njit(cache=True)
def _frame(
    points, index, segment, lateral, heading, curvature,
    kinds, num, starts, directions, lengths, headings,
    knots, coefficients, sample_u, sample_xy, ends,
):  # fmt: skip
    for b in range(points.shape[0]):
        k = index[b]
        px, py = points[b, 0], points[b, 1]
        if not (math.isfinite(px) and math.isfinite(py)):
            lateral[b] = heading[b] = curvature[b] = np.nan
            continue
        if kinds[k] == POLYLINE:
            s = segment[b]
            along = (px - starts[k, s, 0]) * directions[k, s, 0]
            along += (py - starts[k, s, 1]) * directions[k, s, 1]
            if along > lengths[k, s] and s < num[k, 0] - 1:
                s += 1
            segment[b] = s
            rx, ry = px - starts[k, s, 0], py - starts[k, s, 1]
            lateral[b] = directions[k, s, 0] * ry - directions[k, s, 1] * rx
            heading[b] = headings[k, s]
            curvature[b] = 0.0
            continue
        n, count = num[k, 0], num[k, 1]
        best, best_squared = 0, np.inf
        for s in range(count):
            dx, dy = sample_xy[k, s, 0] - px, sample_xy[k, s, 1] - py
            squared = dx * dx + dy * dy
            if squared < best_squared:
                best, best_squared = s, squared
        low = sample_u[k, max(best - 1, 0)]
        high = sample_u[k, min(best + 1, count - 1)]
        u = sample_u[k, best]
        for _ in range(NEWTON_STEPS):
            c = _spline_at(knots[k], coefficients[k], n, u)
            rx, ry = c[0] - px, c[1] - py
            slope = c[2] * rx + c[3] * ry
            bend = c[2] * c[2] + c[3] * c[3] + c[4] * rx + c[5] * ry
            if slope > 0.0:
                high = u
            else:
                low = u
            step = u - slope / bend if bend > 0.0 else 0.5 * (low + high)
            if not (low <= step <= high):
                step = 0.5 * (low + high)
            if abs(step - u) <= 1e-14 * max(1.0, abs(u)):
                u = step
                break
            u = step
        c = _spline_at(knots[k], coefficients[k], n, u)
        speed = math.hypot(c[2], c[3])
        tx, ty = c[2] / speed, c[3] / speed
        lat = tx * (py - c[1]) - ty * (px - c[0])
        squared = (px - c[0]) ** 2 + (py - c[1]) ** 2
        head = math.atan2(ty, tx)
        bend = (c[2] * c[5] - c[3] * c[4]) / speed**3
        for end in range(2):
            ax, ay = ends[k, end, 0, 0], ends[k, end, 0, 1]
            dx, dy = ends[k, end, 1, 0], ends[k, end, 1, 1]
            along = (px - ax) * dx + (py - ay) * dy
            if (along > 0.0) if end == 1 else (along < 0.0):
                fx, fy = ax + along * dx, ay + along * dy
                ray = (px - fx) ** 2 + (py - fy) ** 2
                if ray < squared:
                    squared = ray
                    lat = dx * (py - fy) - dy * (px - fx)
                    head = math.atan2(dy, dx)
                    bend = 0.0
        segment[b] = 0
        lateral[b], heading[b], curvature[b] = lat, head, bend
