"""Smooth parametric curves r(u): the machinery behind ``figure_eight`` and ``random_spline``.

A subclass supplies ``_components(u)`` (position and two derivatives) and initial table nodes.
From them this base builds
- an arc-length table s(u): 8-point Gauss-Legendre per cell, quintic Hermite interpolation
  with the exact s' = |r'| and s'' = r'.r''/|r'| at the nodes, cells halved until the midpoint
  error is below 1e-13 of the length;
- a closest-point search: the exact nearest of the search samples (equally spaced in arc
  length, ``NearestSampleIndex``), safeguarded Newton on u between its neighbours (1e-12),
  and a second polish from the best discrete local minimum on any other stretch of the curve
  that the sampling error cannot rule out, so near-ties pick the truly nearer point.
Open curves continue beyond both ends along their end tangents (rays with zero curvature), so
every query and every reference time has an answer. Accuracy: docs/paths.md.
"""

from __future__ import annotations

import math
from abc import abstractmethod

import numpy as np

from .base import Path, PathQuery, Reference, wrap_angle
from .nearest import NearestSampleIndex
from .numerics import QuinticHermite, cell_integrals, interval_integrals, minimise_bracketed

SEARCH_MARGIN = 5.0
"""Least margin of the closest-point search grid around the curve's bounding box (m)."""
SEARCH_SPACING = 0.5
"""Largest arc length between closest-point search samples (m)."""
SEARCH_TURN = 0.3
"""Largest tangent turn between search samples (rad): spacing <= SEARCH_TURN / max curvature."""
MAX_SEARCH_CELLS = 160
"""Most search-grid cells along the longer side of the grid."""
ARC_TOLERANCE = 1e-13
"""Arc-length table tolerance, relative to max(1 m, length)."""
MAX_REFINEMENTS = 12
"""Most halvings of the arc-length table cells."""
NEWTON_STEPS = 8
"""Newton steps of the arc-length inversion s -> u (quadratic convergence from a cell guess)."""

Components = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class ParametricPath(Path):
    """A regular C2 curve r(u) for u in [nodes[0], nodes[-1]], periodic when ``closed``."""

    @abstractmethod
    def _components(self, u: np.ndarray) -> Components:
        """x, y, x', y', x'', y'' at (n,) parameters u, each (n,)."""

    def curve(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """r(u), dr/du and d2r/du2, each (..., 2), at parameters u of any shape (m per u^k)."""
        u = np.asarray(u, dtype=float)
        x, y, dx, dy, ddx, ddy = self._components(u.reshape(-1))
        shape = u.shape + (2,)
        return (
            np.stack([x, y], axis=-1).reshape(shape),
            np.stack([dx, dy], axis=-1).reshape(shape),
            np.stack([ddx, ddy], axis=-1).reshape(shape),
        )

    @property
    def parameter_range(self) -> tuple[float, float]:
        """(u_start, u_end) of the curve proper (one period when closed)."""
        return float(self._nodes[0]), float(self._nodes[-1])

    # --- tables ---------------------------------------------------------------------------------
    def _build(self, nodes: np.ndarray) -> None:
        """Tabulate arc length from (M+1,) increasing ``nodes`` (knots among them) and sample.

        Cells whose midpoint interpolation misses an independent Gauss-Legendre value by more
        than ARC_TOLERANCE (relative to the length) are halved until none does.
        """
        nodes = np.asarray(nodes, dtype=float)
        for _ in range(MAX_REFINEMENTS):
            self._tabulate(nodes)
            middles = 0.5 * (nodes[:-1] + nodes[1:])
            direct = self._node_arc[:-1] + interval_integrals(self._speed, nodes[:-1], middles)
            bad = np.abs(self._arc(middles) - direct) > ARC_TOLERANCE * max(1.0, self.length)
            if not bad.any():
                break
            nodes = np.sort(np.concatenate([nodes, middles[bad]]))
        self._period = float(nodes[-1] - nodes[0]) if self.closed else math.inf
        x, y, dx, dy, ddx, ddy = self._components(nodes)
        speed = np.hypot(dx, dy)
        self._max_curvature = float(np.max(np.abs(dx * ddy - dy * ddx) / speed**3))
        # Search samples, equally spaced in arc length.
        spacing = SEARCH_TURN / max(self._max_curvature, 1e-9)
        spacing = float(np.clip(spacing, 0.01, SEARCH_SPACING))
        count = max(8, math.ceil(self.length / spacing))
        self._sample_spacing = self.length / count
        arc = np.linspace(0.0, self.length, count + 1)
        self._sample_u = self.parameter_of_arc_length(arc[:-1] if self.closed else arc)
        self._sample_points = self.curve(self._sample_u)[0]
        # Search grid: cells one sample spacing wide (at most MAX_SEARCH_CELLS a side), a
        # margin of SEARCH_MARGIN or a quarter of the extent; farther points see every sample.
        extent = float(np.max(np.ptp(self._sample_points, axis=0)))
        self._search_margin = max(SEARCH_MARGIN, 0.25 * extent)
        self._search_cell = max(
            (extent + 2.0 * self._search_margin) / MAX_SEARCH_CELLS, self._sample_spacing
        )
        self._index: NearestSampleIndex | None = None  # built on the first query
        # Rays continuing an open curve: anchor point and unit tangent at each end.
        self._ends = (
            (np.array([x[0], y[0]]), np.array([dx[0], dy[0]]) / speed[0]),
            (np.array([x[-1], y[-1]]), np.array([dx[-1], dy[-1]]) / speed[-1]),
        )

    def _speed(self, u: np.ndarray) -> np.ndarray:
        _, _, dx, dy, _, _ = self._components(u)
        return np.hypot(dx, dy)

    def _tabulate(self, nodes: np.ndarray) -> None:
        _, _, dx, dy, ddx, ddy = self._components(nodes)
        speed = np.hypot(dx, dy)
        if np.min(speed) <= 1e-9:
            raise ValueError(f"{self.name}: the curve is not regular (|dr/du| = 0)")
        self._nodes = nodes
        self._node_arc = np.concatenate(([0.0], np.cumsum(cell_integrals(self._speed, nodes))))
        self._arc = QuinticHermite(nodes, self._node_arc, speed, (dx * ddx + dy * ddy) / speed)
        self.length = float(self._node_arc[-1])

    def _search_index(self) -> NearestSampleIndex:
        if self._index is None:
            self._index = NearestSampleIndex(
                self._sample_points, self._search_cell, self._search_margin
            )
        return self._index

    # --- arc length -----------------------------------------------------------------------------
    def _wrap(self, u: np.ndarray) -> np.ndarray:
        if not self.closed:
            return u
        return self._nodes[0] + np.mod(u - self._nodes[0], self._period)

    def arc_length_of_parameter(self, u: np.ndarray) -> np.ndarray:
        """(n,) arc length from the start to r(u) (m); wrapped to [0, length) when closed."""
        arc = self._arc(self._wrap(np.asarray(u, dtype=float)))
        if self.closed:
            arc = np.clip(arc, 0.0, np.nextafter(self.length, 0.0))
        return arc

    def parameter_of_arc_length(self, arc_length: np.ndarray) -> np.ndarray:
        """(n,) parameter u at arc lengths in [0, length] (m) (Newton on the arc-length table)."""
        target = np.clip(np.asarray(arc_length, dtype=float), 0.0, self.length)
        cell = np.searchsorted(self._node_arc, target, side="right") - 1
        cell = np.clip(cell, 0, self._nodes.size - 2)
        low, high = self._nodes[cell], self._nodes[cell + 1]
        fraction = (target - self._node_arc[cell]) / (
            self._node_arc[cell + 1] - self._node_arc[cell]
        )
        u = low + fraction * (high - low)
        for _ in range(NEWTON_STEPS):
            u = np.clip(u - (self._arc(u) - target) / self._speed(u), low, high)
        return u

    # --- closest point --------------------------------------------------------------------------
    def _polish(self, px: np.ndarray, py: np.ndarray, sample: np.ndarray) -> np.ndarray:
        """Newton-polish u from search samples ``sample`` (n,) between their neighbours."""
        u = self._sample_u
        last = u.size - 1
        if self.closed:
            low = np.where(sample > 0, u[np.maximum(sample - 1, 0)], u[last] - self._period)
            high = np.where(sample < last, u[np.minimum(sample + 1, last)], self._period)
        else:
            low = u[np.maximum(sample - 1, 0)]
            high = u[np.minimum(sample + 1, last)]
        # Start at the vertex of the parabola through the sampled squared distances of the
        # sample and its neighbours (samples are equally spaced in arc length).
        sx, sy = self._sample_points[:, 0], self._sample_points[:, 1]
        before, after = np.maximum(sample - 1, 0), np.minimum(sample + 1, last)
        if self.closed:
            before, after = (sample - 1) % u.size, (sample + 1) % u.size
        a = (sx[before] - px) ** 2 + (sy[before] - py) ** 2
        b = (sx[sample] - px) ** 2 + (sy[sample] - py) ** 2
        c = (sx[after] - px) ** 2 + (sy[after] - py) ** 2
        curvature = a - 2.0 * b + c
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = np.clip(np.where(curvature > 0.0, 0.5 * (a - c) / curvature, 0.0), -1.0, 1.0)
        start = u[sample]
        start = start + np.where(shift > 0.0, high - start, start - low) * shift
        result = u[sample].copy()
        todo = np.arange(sample.size)
        if not self.closed:
            # A point beyond an end whose nearest sample is that end: the curve's closest
            # point is the end itself (the ray takes over there), no iteration needed.
            beyond = np.zeros(sample.size, dtype=bool)
            for end, (anchor, direction) in enumerate(self._ends):
                along = (px - anchor[0]) * direction[0] + (py - anchor[1]) * direction[1]
                at_end = sample == (last if end else 0)
                beyond |= at_end & ((along >= 0.0) if end else (along <= 0.0))
            todo = np.flatnonzero(~beyond)
        tx, ty = px[todo], py[todo]

        def derivatives(x: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            cx, cy, dx, dy, ddx, ddy = self._components(x)
            rx, ry = cx - tx[index], cy - ty[index]
            return dx * rx + dy * ry, dx * dx + dy * dy + ddx * rx + ddy * ry

        result[todo] = minimise_bracketed(derivatives, start[todo], low[todo], high[todo])
        return self._wrap(result)

    def _squared_distance(self, px: np.ndarray, py: np.ndarray, u: np.ndarray) -> np.ndarray:
        x, y = self._components(u)[:2]
        return (x - px) ** 2 + (y - py) ** 2

    def closest_parameter(self, points: np.ndarray) -> np.ndarray:
        """(n,) parameter of the closest curve point to (n, 2) finite points (rays excluded)."""
        px, py = points[:, 0].copy(), points[:, 1].copy()
        nearest, found = self._search_index().nearest(points)
        u = self._polish(px, py, nearest)
        squared = self._squared_distance(px, py, u)
        # Rivals: discrete local minima on another stretch of the curve (more than two samples
        # from the nearest) whose sampled squared distance is within the sampling error,
        # 0.5 h^2 (1 + curvature distance) with a factor 2 of safety, of the polished one.
        # Such a stretch may hide a truly nearer point: polish its best sample too.
        slack = 0.5 * self._sample_spacing**2 * (1.0 + self._max_curvature * np.sqrt(squared))
        close = np.flatnonzero(found.squared <= (squared + slack + 1e-12)[found.owner])
        owner, sample = found.owner[close], found.index[close]
        count = self._sample_u.size
        gap = np.abs(sample - nearest[owner])
        if self.closed:
            gap = np.minimum(gap, count - gap)
        far = gap > 2
        owner, sample, value = owner[far], sample[far], found.squared[close][far]
        if owner.size == 0:
            return u
        # Keep discrete local minima along the curve (its ends count for an open curve).
        sx, sy = self._sample_points[:, 0], self._sample_points[:, 1]
        local = np.ones(owner.size, dtype=bool)
        for step in (-1, 1):
            neighbour = sample + step
            if self.closed:
                neighbour %= count
            valid = (neighbour >= 0) & (neighbour < count)
            neighbour = np.clip(neighbour, 0, count - 1)
            neighbour_squared = (sx[neighbour] - px[owner]) ** 2 + (sy[neighbour] - py[owner]) ** 2
            local &= ~valid | (value <= neighbour_squared)
        owner, sample, value = owner[local], sample[local], value[local]
        if owner.size == 0:
            return u
        order = np.lexsort((value, owner))
        first = np.ones(order.size, dtype=bool)
        first[1:] = owner[order[1:]] != owner[order[:-1]]
        owner, sample = owner[order[first]], sample[order[first]]
        other = self._polish(px[owner], py[owner], sample)
        better = self._squared_distance(px[owner], py[owner], other) < squared[owner]
        u[owner[better]] = other[better]
        return u

    # --- Path interface -------------------------------------------------------------------------
    def _query_flat(self, points: np.ndarray, segment: np.ndarray | None) -> PathQuery:
        u = self.closest_parameter(points)
        x, y, dx, dy, ddx, ddy = self._components(u)
        speed = np.hypot(dx, dy)
        tx, ty = dx / speed, dy / speed
        curvature = (dx * ddy - dy * ddx) / speed**3
        arc_length = self.arc_length_of_parameter(u)
        px, py = points[:, 0], points[:, 1]
        if not self.closed:
            squared = (px - x) ** 2 + (py - y) ** 2
            for end, (anchor, direction) in enumerate(self._ends):
                along = (px - anchor[0]) * direction[0] + (py - anchor[1]) * direction[1]
                foot_x, foot_y = anchor[0] + along * direction[0], anchor[1] + along * direction[1]
                ray_squared = (px - foot_x) ** 2 + (py - foot_y) ** 2
                wins = ((along > 0.0) if end else (along < 0.0)) & (ray_squared < squared)
                if not wins.any():
                    continue
                squared = np.where(wins, ray_squared, squared)
                x, y = np.where(wins, foot_x, x), np.where(wins, foot_y, y)
                tx, ty = np.where(wins, direction[0], tx), np.where(wins, direction[1], ty)
                arc_length = np.where(wins, along + (self.length if end else 0.0), arc_length)
                curvature = np.where(wins, 0.0, curvature)
        return PathQuery(
            lateral=tx * (py - y) - ty * (px - x),
            heading=wrap_angle(np.arctan2(ty, tx)),
            curvature=curvature,
            arc_length=arc_length,
            segment=np.zeros(u.shape, dtype=np.int64),
            closest=np.stack([x, y], axis=-1),
        )

    def at_arc_length(self, arc_length: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points (n, 2), headings (n,) (rad) and curvatures (n,) (1/m) at (n,) arc lengths (m).

        Closed curves wrap the arc length; open ones continue along their end rays.
        """
        arc_length = np.asarray(arc_length, dtype=float)
        if self.closed:
            arc_length = np.mod(arc_length, self.length)
        x, y, dx, dy, ddx, ddy = self._components(self.parameter_of_arc_length(arc_length))
        speed = np.hypot(dx, dy)
        tx, ty = dx / speed, dy / speed
        curvature = (dx * ddy - dy * ddx) / speed**3
        if not self.closed:
            for end, (anchor, direction) in enumerate(self._ends):
                along = arc_length - self.length if end else arc_length
                beyond = along > 0.0 if end else along < 0.0
                x = np.where(beyond, anchor[0] + along * direction[0], x)
                y = np.where(beyond, anchor[1] + along * direction[1], y)
                tx, ty = np.where(beyond, direction[0], tx), np.where(beyond, direction[1], ty)
                curvature = np.where(beyond, 0.0, curvature)
        return np.stack([x, y], axis=-1), wrap_angle(np.arctan2(ty, tx)), curvature

    def _reference_flat(self, times: np.ndarray) -> Reference:
        speed = self._kwargs["reference_speed"]
        position, heading, curvature = self.at_arc_length(speed * times)
        return Reference(
            x=position[:, 0],
            y=position[:, 1],
            heading=heading,
            speed=np.full(times.shape, speed),
            turn_rate=speed * curvature,
        )

    def _sample(self, num: int, length: float | None) -> np.ndarray:
        arc_length = np.linspace(0.0, self.length if length is None else length, num)
        return self.at_arc_length(arc_length)[0]
