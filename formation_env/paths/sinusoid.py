"""Paper A's ``sinusoid``: y = f(x) = amplitude sin(wavenumber x) + slope x + offset, in +x.

Closest points: the closest x lies within D of the point's own x, D being any known distance
to the curve; a per-point grid over [px - D, px + D] finds the discrete local minima of the
squared distance, the two best are polished by safeguarded Newton (to 1e-12) and the nearer
wins. Arc length: the integrand sqrt(1 + f'^2) has period 2 pi / wavenumber, so one period is
tabulated (Gauss-Legendre cells, quintic Hermite interpolation, ~1e-12 m) and whole periods
are added. Details and accuracy: docs/paths.md.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Path, PathQuery, Reference, check_real
from .numerics import QuinticHermite, cell_integrals, interval_integrals, minimise_bracketed

MAX_GRID_LEVEL = 12
"""At most 2^12 grid cells per closest-point window (beyond, the cells grow with the window)."""
SAMPLE_HORIZON = 90.0
"""Default ``sample`` stretch: what the reference covers in paper A's T = 90 s (s)."""


class SinusoidPath(Path):
    """The graph of f(x) = A sin(k x) + m x + c traversed in +x; arc length 0 at x = x0."""

    name = "sinusoid"
    description = "paper A's y = A sin(k x) + m x + c in +x, reference x_r = x0 + speed_x t"

    def __init__(
        self,
        amplitude: float = 1.0,
        wavenumber: float = 0.5,
        slope: float = 0.5,
        offset: float = 1.0,
        x0: float = 3.0,
        speed_x: float = 0.5,
    ) -> None:
        """Arguments: ``amplitude`` A (m), ``wavenumber`` k (rad/m, > 0), ``slope`` m (-),
        ``offset`` c (m), ``x0`` start of the reference and of the arc length (m), ``speed_x``
        a = dx_r/dt of the reference (m/s, > 0)."""
        name = self.name
        super().__init__(
            amplitude=check_real(name, "amplitude", amplitude, -1e3, 1e3),
            wavenumber=check_real(name, "wavenumber", wavenumber, 0.0, 1e3, low_open=True),
            slope=check_real(name, "slope", slope, -1e3, 1e3),
            offset=check_real(name, "offset", offset),
            x0=check_real(name, "x0", x0),
            speed_x=check_real(name, "speed_x", speed_x, 0.0, 100.0, low_open=True),
        )
        self._amplitude = self._kwargs["amplitude"]
        self._wavenumber = self._kwargs["wavenumber"]
        self._slope = self._kwargs["slope"]
        self._offset = self._kwargs["offset"]
        self._x0 = self._kwargs["x0"]
        self._period = 2.0 * math.pi / self._wavenumber
        # Grid spacing of the closest-point search: well inside one wiggle of the curve.
        self._search_spacing = min(self._period / 32.0, 0.5)
        self._max_slope = abs(self._amplitude) * self._wavenumber + abs(self._slope)
        self._max_second = abs(self._amplitude) * self._wavenumber**2
        self._build_arc_length_table()
        self._start_arc_length = float(self._primitive(np.array([self._x0]))[0])

    # --- the curve ------------------------------------------------------------------------------
    def _f(self, x: np.ndarray) -> np.ndarray:
        return self._amplitude * np.sin(self._wavenumber * x) + self._slope * x + self._offset

    def _derivatives(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """f, f' and f'' at x."""
        phase = self._wavenumber * x
        sine, cosine = np.sin(phase), np.cos(phase)
        value = self._amplitude * sine + self._slope * x + self._offset
        first = self._amplitude * self._wavenumber * cosine + self._slope
        second = -self._amplitude * self._wavenumber**2 * sine
        return value, first, second

    def _speed(self, x: np.ndarray) -> np.ndarray:
        """ds/dx = sqrt(1 + f'(x)^2)."""
        return np.hypot(
            1.0, self._amplitude * self._wavenumber * np.cos(self._wavenumber * x) + self._slope
        )

    # --- arc length -----------------------------------------------------------------------------
    def _build_arc_length_table(self) -> None:
        """Tabulate S(x) = int_0^x sqrt(1 + f'^2) over one period; refine until ~1e-13 relative."""
        cells = 64
        while True:
            nodes = np.linspace(0.0, self._period, cells + 1)
            values = np.concatenate(([0.0], np.cumsum(cell_integrals(self._speed, nodes))))
            _, first, second = self._derivatives(nodes)
            speed = np.hypot(1.0, first)
            table = QuinticHermite(nodes, values, speed, first * second / speed)
            middles = 0.5 * (nodes[:-1] + nodes[1:])
            exact = values[:-1] + interval_integrals(self._speed, nodes[:-1], middles)
            error = np.max(np.abs(table(middles) - exact))
            if error <= 1e-13 * max(1.0, values[-1]) or cells >= 2**16:
                break
            cells *= 2
        self._table = table
        self._period_length = float(values[-1])

    def _primitive(self, x: np.ndarray) -> np.ndarray:
        """S(x) = int_0^x sqrt(1 + f'^2) dx (m): whole periods plus the tabulated remainder."""
        periods = np.floor(x / self._period)
        remainder = np.clip(x - periods * self._period, 0.0, self._period)
        return periods * self._period_length + self._table(remainder)

    def arc_length_at(self, x: np.ndarray) -> np.ndarray:
        """Arc length (m) from x0 to x along the curve (negative for x < x0), any shape."""
        x = np.asarray(x, dtype=float)
        return (self._primitive(x.reshape(-1)) - self._start_arc_length).reshape(x.shape)

    # --- closest point --------------------------------------------------------------------------
    def closest_x(self, points: np.ndarray) -> np.ndarray:
        """(n,) x of the closest curve point to each of (n, 2) finite points."""
        px, py = points[:, 0].copy(), points[:, 1].copy()
        # Two distances to curve points that bound the closest distance D, hence |x - px| <= D:
        # straight below/above the point, and above/below its foot on the mean line.
        foot = (px + self._slope * (py - self._offset)) / (1.0 + self._slope**2)
        bound = np.minimum(np.abs(py - self._f(px)), np.hypot(px - foot, py - self._f(foot)))
        # Windows of 2^level grid cells, level chosen per point so the cells stay below the
        # search spacing; points are grouped by level (few groups, each one array operation).
        needed = np.ceil(2.0 * bound / self._search_spacing)
        level = np.clip(np.ceil(np.log2(np.maximum(needed, 1.0))), 2, MAX_GRID_LEVEL)
        level = level.astype(int)
        result = np.empty(px.shape)
        for grid_level in np.unique(level):
            chosen = np.flatnonzero(level == grid_level)
            result[chosen] = self._closest_in_window(
                px[chosen], py[chosen], bound[chosen], 2**grid_level
            )
        return result

    def _closest_in_window(
        self, px: np.ndarray, py: np.ndarray, half_width: np.ndarray, cells: int
    ) -> np.ndarray:
        """Closest x for points whose closest x lies in [px - half_width, px + half_width]."""
        step = 2.0 * half_width / cells
        # One extra sample beyond each end of the window, so that every local minimum inside
        # the window shows as an interior discrete local minimum.
        grid = px[:, None] + step[:, None] * (np.arange(-1, cells + 2) - 0.5 * cells)
        squared = (grid - px[:, None]) ** 2 + (self._f(grid) - py[:, None]) ** 2
        inner = squared[:, 1:-1]
        local = (inner <= squared[:, :-2]) & (inner <= squared[:, 2:])
        masked = np.where(local, inner, np.inf)
        rows = np.arange(px.size)
        best = np.argmin(masked, axis=1)
        best_value = masked[rows, best]
        masked[rows, best] = np.inf
        second = np.argmin(masked, axis=1)
        second_value = masked[rows, second]
        # The runner-up may hide a nearer point only if its sampled squared distance is within
        # the sampling error: d2/dx2 |r - p|^2 = 2 (1 + f'^2 + (f - py) f'') over (step/2)^2,
        # with a factor 2 of safety.
        curvature_term = half_width * (1.0 + 2.0 * self._max_slope) * self._max_second
        slack = 0.5 * step**2 * (1.0 + self._max_slope**2 + curvature_term) + 1e-12
        runner_up = np.flatnonzero(second_value <= best_value + slack)
        rows = np.concatenate([rows, runner_up])
        columns = np.concatenate([best, second[runner_up]]) + 1
        # Start at the vertex of the parabola through the sample and its two neighbours.
        before, centre, after = (squared[rows, columns + k] for k in (-1, 0, 1))
        curvature = before - 2.0 * centre + after
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = np.where(curvature > 0.0, 0.5 * (before - after) / curvature, 0.0)
        start = grid[rows, columns] + np.clip(shift, -1.0, 1.0) * step[rows]
        cx, cy = px[rows], py[rows]

        def derivatives(x: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            value, first, second = self._derivatives(x)
            residual = value - cy[index]
            return (x - cx[index]) + residual * first, 1.0 + first**2 + residual * second

        low, high = grid[rows, columns - 1], grid[rows, columns + 1]
        polished = minimise_bracketed(derivatives, start, low, high)
        result = polished[: px.size]
        if runner_up.size:
            other = polished[px.size :]
            first_squared = (result[runner_up] - px[runner_up]) ** 2 + (
                self._f(result[runner_up]) - py[runner_up]
            ) ** 2
            other_squared = (other - px[runner_up]) ** 2 + (self._f(other) - py[runner_up]) ** 2
            better = other_squared < first_squared
            result[runner_up[better]] = other[better]
        return result

    # --- Path interface -------------------------------------------------------------------------
    def _query_flat(self, points: np.ndarray, segment: np.ndarray | None) -> PathQuery:
        x = self.closest_x(points)
        value, first, second = self._derivatives(x)
        speed = np.hypot(1.0, first)
        relative_x, relative_y = points[:, 0] - x, points[:, 1] - value
        return PathQuery(
            lateral=(relative_y - first * relative_x) / speed,
            heading=np.arctan(first),
            curvature=second / speed**3,
            arc_length=self.arc_length_at(x),
            segment=np.zeros(x.shape, dtype=np.int64),
            closest=np.stack([x, value], axis=-1),
        )

    def _reference_flat(self, times: np.ndarray) -> Reference:
        speed_x = self._kwargs["speed_x"]
        x = self._x0 + speed_x * times
        value, first, second = self._derivatives(x)
        return Reference(
            x=x,
            y=value,
            heading=np.arctan(first),
            speed=speed_x * np.hypot(1.0, first),
            turn_rate=speed_x * second / (1.0 + first**2),
        )

    def _sample(self, num: int, length: float | None) -> np.ndarray:
        if length is None:
            end_x = self._x0 + SAMPLE_HORIZON * self._kwargs["speed_x"]
            length = float(self.arc_length_at(np.array([end_x]))[0])
        # Invert s(x) on a dense grid (s' >= 1, so x - x0 <= s): plotting accuracy suffices.
        grid = np.linspace(self._x0, self._x0 + length, 16 * num + 1)
        x = np.interp(np.linspace(0.0, length, num), self.arc_length_at(grid), grid)
        return np.stack([x, self._f(x)], axis=-1)
