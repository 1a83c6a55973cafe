"""The scripted leader's path frame, compiled: one numba call per step for the whole batch.

With a family of paths (``Randomization.paths``), :meth:`PathPool.query` runs one numpy query
per path in use, and at a few formations per path its fixed cost (a spline query is ~100 small
numpy calls) dominated the whole training loop. :class:`CompiledFrame` stacks the family's
paths, every built-in kind (``l_shape``, ``straight``, ``circle``, ``figure_eight``,
``sinusoid``, ``random_spline``), into padded arrays (:class:`FrameArrays`) and answers, for
every formation on its own path, the segment-switching rule and (lateral, heading, curvature) at
the closest point — what the path-following leader reads — in one compiled loop; and the
time-parametrised reference a tracking leader reads (``reference_compiled.py``).

Same definitions and the same steps as the numpy queries (docs/paths.md): polylines answer on
the given segment's line after the switch rule, the circle in closed form, the curves as
``curves_compiled.py`` says; the two agree to rounding (tests/test_path_family.py).
:meth:`PathPool.frame` uses this kernel for every family of built-in paths, a single path too
(first for families; since the compiled control step also for one path, where the numpy query
alone cost ~5x the physics of a batch-1 step). A path of another class (a user's own ``Path``
subclass), or a curve longer than :data:`MAX_SCAN_SAMPLES` search samples, has no compiled
form: its family takes the numpy queries.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numba
import numpy as np

from . import curves_compiled as curves
from .base import Path
from .circle import CirclePath
from .curves_compiled import CIRCLE, FIGURE_EIGHT, POLYLINE, SINUSOID, SPLINE
from .figure_eight import FigureEightPath
from .lines import LShapePath, StraightPath
from .sinusoid import SinusoidPath
from .spline import RandomSplinePath

KINDS = {LShapePath: POLYLINE, StraightPath: POLYLINE, RandomSplinePath: SPLINE,
         CirclePath: CIRCLE, FigureEightPath: FIGURE_EIGHT, SinusoidPath: SINUSOID}  # fmt: skip
"""The path classes with a compiled form, and their kinds (exact classes: a subclass may
redefine the queries)."""


MAX_SCAN_SAMPLES = 4096
"""The most search samples of a curve the compiled frame scans (a curve ~2 km long at the
0.5 m spacing); a family with a longer curve keeps the numpy queries, whose grid index looks
at a few samples a point however long the curve."""


def supports(paths: Sequence[Path]) -> bool:
    """True when every path of the family has a compiled frame and reference: a built-in
    class, and a curve of at most :data:`MAX_SCAN_SAMPLES` search samples."""
    return all(
        type(p) in KINDS and len(getattr(p, "_sample_u", ())) <= MAX_SCAN_SAMPLES for p in paths
    )


class FrameArrays(NamedTuple):
    """A family's paths stacked (P paths, padded), as the compiled queries read them."""

    kinds: np.ndarray  # (P,) int64 POLYLINE, SPLINE, CIRCLE, FIGURE_EIGHT or SINUSOID
    num: np.ndarray  # (P, 3) int64: a polyline's segments; a curve's (knots, samples, table)
    scalars: np.ndarray  # (P, SCALARS) per kind (curves_compiled's column names)
    starts: np.ndarray  # (P, S, 2) a polyline's segment starts
    directions: np.ndarray  # (P, S, 2) ... unit directions
    lengths: np.ndarray  # (P, S) ... lengths (the last only fixes the direction)
    headings: np.ndarray  # (P, S) ... headings
    offsets: np.ndarray  # (P, S) ... arc lengths at their starts
    knots: np.ndarray  # (P, K) a spline's knots
    coefficients: np.ndarray  # (P, K - 1, 2, 4) its pieces' c0..c3 per axis
    sample_u: np.ndarray  # (P, N) a curve's search samples: parameters
    sample_xy: np.ndarray  # (P, N, 2) ... and points
    ends: np.ndarray  # (P, 2, 2, 2) an open curve's end rays: (end, anchor | direction, xy)
    table: np.ndarray  # (P, 4, M) a curve's arc-length table: nodes, s, s', s''


class CompiledFrame:
    """Stacked arrays of a path family; :meth:`frame` is the compiled query."""

    def __init__(self, paths: Sequence[Path]) -> None:
        if not supports(paths):
            names = sorted({repr(p) for p in paths if not supports([p])})
            raise ValueError(
                "CompiledFrame supports the built-in path classes with at most "
                f"{MAX_SCAN_SAMPLES} search samples, got {names}"
            )
        count = len(paths)
        lines = [p for p in paths if KINDS[type(p)] == POLYLINE]
        curves_ = [p for p in paths if KINDS[type(p)] in (SPLINE, FIGURE_EIGHT)]
        splines = [p for p in curves_ if isinstance(p, RandomSplinePath)]
        segments = max([p.num_segments for p in lines], default=1)
        knots = max([p.knots.size for p in splines], default=2)
        samples = max([p._sample_u.size for p in curves_], default=1)
        nodes = max([p._nodes.size for p in curves_], default=1)
        kinds = np.array([KINDS[type(p)] for p in paths], dtype=np.int64)
        a = FrameArrays(
            kinds, np.zeros((count, 3), np.int64), np.zeros((count, curves.SCALARS)),
            np.zeros((count, segments, 2)), np.zeros((count, segments, 2)),
            np.zeros((count, segments)), np.zeros((count, segments)),
            np.zeros((count, segments)), np.full((count, knots), np.inf),
            np.zeros((count, max(knots - 1, 1), 2, 4)), np.zeros((count, samples)),
            np.zeros((count, samples, 2)), np.zeros((count, 2, 2, 2)),
            np.zeros((count, 4, nodes)),
        )  # fmt: skip
        for k, path in enumerate(paths):
            _stack(path, k, a)
        self.arrays = a
        """The stacked arrays (:class:`FrameArrays`) for compiled callers of :func:`_frame`
        and ``reference_compiled.references`` (baselines/fused_step.py)."""

    def frame(
        self, points: np.ndarray, segment: np.ndarray, index: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(segment after the switch rule, lateral, heading, curvature), each (B,), for the
        points (B, 2) of formations following paths ``index`` (B,) on ``segment`` (B,)."""
        points = np.ascontiguousarray(points, dtype=float)
        out_segment = np.asarray(segment, dtype=np.int64).copy()
        index = np.ascontiguousarray(index, dtype=np.int64)
        batch = len(points)
        if points.shape != (batch, 2) or (batch,) != out_segment.shape or (batch,) != index.shape:
            raise ValueError(
                f"CompiledFrame.frame: points {points.shape}, segment {out_segment.shape} and "
                f"index {index.shape} must be (B, 2), (B,) and (B,)"
            )
        lateral, heading, curvature = (np.empty(batch) for _ in range(3))
        _frame(points, index, out_segment, lateral, heading, curvature, self.arrays)
        return out_segment, lateral, heading, curvature


def _stack(path: Path, k: int, a: FrameArrays) -> None:
    """Path ``k``'s constants into the family's arrays."""
    kind = a.kinds[k]
    row = a.scalars[k]
    if kind == SINUSOID:
        kw = path._kwargs
        row[curves.SPEED] = kw["speed_x"]
        row[curves.AMPLITUDE], row[curves.WAVENUMBER] = kw["amplitude"], kw["wavenumber"]
        row[curves.SLOPE], row[curves.OFFSET], row[curves.X0] = kw["slope"], kw["offset"], kw["x0"]
        row[curves.SEARCH_SPACING] = path._search_spacing
        row[curves.MAX_SLOPE], row[curves.MAX_SECOND] = path._max_slope, path._max_second
        return
    row[curves.SPEED] = path._kwargs["reference_speed"]
    if kind == POLYLINE:
        n = path.num_segments
        a.num[k, 0] = n
        a.starts[k, :n], a.directions[k, :n] = path._starts, path._directions
        a.lengths[k, :n], a.headings[k, :n] = path._segment_lengths, path._headings
        a.offsets[k, :n] = path._offsets
        return
    if kind == CIRCLE:
        row[curves.CENTER_X], row[curves.CENTER_Y] = path._center
        row[curves.RADIUS], row[curves.SIGN] = path._radius, path._sign
        return
    s, m = path._sample_u.size, path._nodes.size
    a.num[k, 1:] = s, m
    row[curves.CLOSED] = float(path.closed)
    row[curves.PERIOD], row[curves.LENGTH] = path._period, path.length
    row[curves.MAX_CURVATURE] = path._max_curvature
    row[curves.SAMPLE_SPACING] = path._sample_spacing
    a.sample_u[k, :s], a.sample_xy[k, :s] = path._sample_u, path._sample_points
    table = path._arc
    a.table[k, :, :m] = table.nodes, table.values, table.first, table.second
    for end, (anchor, direction) in enumerate(path._ends):
        a.ends[k, end, 0], a.ends[k, end, 1] = anchor, direction
    if kind == FIGURE_EIGHT:
        row[curves.SIZE] = path._size
        return
    n = path.knots.size
    a.num[k, 0] = n
    a.knots[k, :n] = path.knots
    for axis in range(2):
        for power in range(4):
            a.coefficients[k, : n - 1, axis, power] = path._axis_coefficients[axis][power]


@numba.njit(cache=True)
def _frame(points, index, segment, lateral, heading, curvature, f):
    squares = np.empty(f.sample_u.shape[1])  # the curves' scratch space
    for b in range(points.shape[0]):
        k = index[b]
        if k < 0 or k >= f.kinds.size:
            raise ValueError("CompiledFrame.frame: a path index outside the family")
        s = segment[b]
        if s < 0 or s >= max(f.num[k, 0], 1) or (s > 0 and f.kinds[k] != POLYLINE):
            raise ValueError("CompiledFrame.frame: a segment index outside its path's segments")
        px, py = points[b, 0], points[b, 1]
        if not (math.isfinite(px) and math.isfinite(py)):
            lateral[b] = heading[b] = curvature[b] = np.nan
            continue
        kind = f.kinds[k]
        if kind == POLYLINE:
            along = (px - f.starts[k, s, 0]) * f.directions[k, s, 0]
            along += (py - f.starts[k, s, 1]) * f.directions[k, s, 1]
            if along > f.lengths[k, s] and s < f.num[k, 0] - 1:
                s += 1
            segment[b] = s
            rx, ry = px - f.starts[k, s, 0], py - f.starts[k, s, 1]
            lateral[b] = f.directions[k, s, 0] * ry - f.directions[k, s, 1] * rx
            heading[b] = f.headings[k, s]
            curvature[b] = 0.0
            continue
        segment[b] = 0
        if kind == CIRCLE:
            row = f.scalars[k]
            rx, ry = px - row[curves.CENTER_X], py - row[curves.CENTER_Y]
            sign = row[curves.SIGN]
            lateral[b] = sign * (row[curves.RADIUS] - math.hypot(rx, ry))
            heading[b] = curves.wrap(math.atan2(ry, rx) + sign * 0.5 * np.pi)
            curvature[b] = sign / row[curves.RADIUS]
        elif kind == SINUSOID:
            x = curves.closest_x(*curves.curve(f, k), px, py)
            value, first, second = curves.sinusoid_at(f.scalars[k], x)
            speed = math.hypot(1.0, first)
            lateral[b] = ((py - value) - first * (px - x)) / speed
            heading[b] = math.atan(first)
            curvature[b] = second / speed**3
        else:
            lateral[b], heading[b], curvature[b] = _curve_frame(
                *curves.curve(f, k), *curves.samples(f, k), px, py, squares
            )


@numba.njit(cache=True)
def _curve_frame(kind, row, knots, count, coefficients, n, u_samples, xy, ends, px, py, squares):
    """(lateral, heading, curvature) of a parametric curve at its closest point to p, the end
    rays of an open curve winning where nearer (``ParametricPath._query_flat``)."""
    u = curves.closest_parameter(
        kind, row, knots, count, coefficients, n, u_samples, xy, ends, px, py, squares
    )
    x, y, dx, dy, ddx, ddy = curves.components(kind, row, knots, count, coefficients, u)
    speed = math.hypot(dx, dy)
    tx, ty = dx / speed, dy / speed
    bend = (dx * ddy - dy * ddx) / speed**3
    if row[curves.CLOSED] == 0.0:
        squared = (px - x) ** 2 + (py - y) ** 2
        for end in range(2):
            ax, ay = ends[end, 0, 0], ends[end, 0, 1]
            ex, ey = ends[end, 1, 0], ends[end, 1, 1]
            along = (px - ax) * ex + (py - ay) * ey
            if (along > 0.0) if end == 1 else (along < 0.0):
                fx, fy = ax + along * ex, ay + along * ey
                ray = (px - fx) ** 2 + (py - fy) ** 2
                if ray < squared:
                    squared, x, y, tx, ty, bend = ray, fx, fy, ex, ey, 0.0
    return tx * (py - y) - ty * (px - x), curves.wrap(math.atan2(ty, tx)), bend
