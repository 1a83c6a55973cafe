"""The ``random_spline`` path: a seeded, C2 cubic spline through random waypoints.

Waypoints: w_0 = (0, 0); leg i has heading psi_i = psi_{i-1} + U(-max_turn, max_turn) with
psi_{-1} = 0 and length spacing * U(0.75, 1.25), drawn from ``np.random.default_rng(seed)``
(turns first, then lengths). Each coordinate is a cubic spline in the chord-length parameter u
(u_i = the summed leg lengths, an arc-length-like parameter), clamped at the start to
r'(0) = (1, 0) (heading 0) and natural at the end (r'' = 0, so the end ray joins in C2).
"""

from __future__ import annotations

import math

import numpy as np

from .base import check_int, check_real
from .parametric import Components, ParametricPath

TABLE_SPACING = 0.25
"""Initial arc length between arc-length table nodes (m); the table refines itself."""
MAX_TABLE_CELLS = 4096
LEG_LENGTH_SPREAD = 0.25
"""Leg lengths are spacing * U(1 - spread, 1 + spread)."""


def random_waypoints(seed: int, num_waypoints: int, spacing: float, max_turn: float) -> np.ndarray:
    """(num_waypoints, 2) waypoints from (0, 0), legs ~``spacing`` m, turns <= ``max_turn`` rad."""
    generator = np.random.default_rng(seed)
    turns = generator.uniform(-max_turn, max_turn, num_waypoints - 1)
    lengths = spacing * generator.uniform(
        1.0 - LEG_LENGTH_SPREAD, 1.0 + LEG_LENGTH_SPREAD, num_waypoints - 1
    )
    headings = np.cumsum(turns)
    legs = lengths[:, None] * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    return np.vstack([np.zeros((1, 2)), np.cumsum(legs, axis=0)])


def cubic_spline_coefficients(
    knots: np.ndarray, values: np.ndarray, start_slope: np.ndarray
) -> np.ndarray:
    """(K-1, 4, D) coefficients c0..c3 of r = c0 + c1 t + c2 t^2 + c3 t^3, t = u - knots[i].

    The cubic spline through ``values`` (K, D) at ``knots`` (K,): clamped slope at the first
    knot, natural (zero second derivative) at the last. Solved for the knot second derivatives
    (the moments) with a dense linear solve; K is small.
    """
    count = knots.size
    widths = np.diff(knots)
    slopes = np.diff(values, axis=0) / widths[:, None]
    matrix = np.zeros((count, count))
    right = np.zeros((count, values.shape[1]))
    matrix[0, 0], matrix[0, 1] = 2.0 * widths[0], widths[0]
    right[0] = 6.0 * (slopes[0] - start_slope)
    for i in range(1, count - 1):
        matrix[i, i - 1 : i + 2] = widths[i - 1], 2.0 * (widths[i - 1] + widths[i]), widths[i]
        right[i] = 6.0 * (slopes[i] - slopes[i - 1])
    matrix[-1, -1] = 1.0  # natural end: zero moment
    moments = np.linalg.solve(matrix, right)
    coefficients = np.empty((count - 1, 4, values.shape[1]))
    coefficients[:, 0] = values[:-1]
    coefficients[:, 1] = slopes - widths[:, None] * (2.0 * moments[:-1] + moments[1:]) / 6.0
    coefficients[:, 2] = 0.5 * moments[:-1]
    coefficients[:, 3] = (moments[1:] - moments[:-1]) / (6.0 * widths[:, None])
    return coefficients


class RandomSplinePath(ParametricPath):
    """An open C2 curve from (0, 0) heading 0 through seeded random waypoints (see module doc).

    Beyond its ends the path continues along the end tangents (rays, zero curvature).
    """

    name = "random_spline"
    description = "seeded C2 cubic spline from (0, 0) heading 0 through random waypoints"

    def __init__(
        self,
        seed: int = 0,
        num_waypoints: int = 8,
        spacing: float = 5.0,
        max_turn: float = 0.6,
        reference_speed: float = 1.0,
    ) -> None:
        """Arguments: ``seed`` (int >= 0), ``num_waypoints`` including the start (2..500),
        ``spacing`` mean leg length (m, > 0), ``max_turn`` largest heading change between
        legs (rad, [0, pi/2]), ``reference_speed`` (m/s, > 0)."""
        name = self.name
        super().__init__(
            seed=check_int(name, "seed", seed, 0, 2**63 - 1),
            num_waypoints=check_int(name, "num_waypoints", num_waypoints, 2, 500),
            spacing=check_real(name, "spacing", spacing, 0.0, 1e4, low_open=True),
            max_turn=check_real(name, "max_turn", max_turn, 0.0, 0.5 * math.pi),
            reference_speed=check_real(
                name, "reference_speed", reference_speed, 0.0, 100.0, low_open=True
            ),
        )
        kwargs = self._kwargs
        self.waypoints = random_waypoints(
            kwargs["seed"], kwargs["num_waypoints"], kwargs["spacing"], kwargs["max_turn"]
        )
        """(num_waypoints, 2) the waypoints the spline passes through (m)."""
        chords = np.hypot(*np.diff(self.waypoints, axis=0).T)
        self.knots = np.concatenate(([0.0], np.cumsum(chords)))
        """(num_waypoints,) chord-length parameter of each waypoint (m)."""
        coefficients = cubic_spline_coefficients(self.knots, self.waypoints, np.array([1.0, 0.0]))
        # Per axis, the four (K-1,) coefficient arrays c0..c3, contiguous for fast gathers.
        self._axis_coefficients = [
            tuple(np.ascontiguousarray(coefficients[:, k, axis]) for k in range(4))
            for axis in range(2)
        ]
        # Initial table nodes: every spline piece cut into equal cells (the table refines).
        spacing = max(TABLE_SPACING, self.knots[-1] / MAX_TABLE_CELLS)
        pieces = [
            np.linspace(self.knots[i], self.knots[i + 1], max(4, math.ceil(chord / spacing)) + 1)[
                :-1
            ]
            for i, chord in enumerate(chords)
        ]
        self._build(np.concatenate(pieces + [self.knots[-1:]]))

    def _components(self, u: np.ndarray) -> Components:
        piece = np.searchsorted(self.knots, u, side="right") - 1
        piece = np.clip(piece, 0, self.knots.size - 2)
        t = u - self.knots[piece]
        values = []
        for c0, c1, c2, c3 in self._axis_coefficients:
            a, b, c, d = c0[piece], c1[piece], c2[piece], c3[piece]
            values.append(
                (
                    a + t * (b + t * (c + t * d)),
                    b + t * (2.0 * c + 3.0 * t * d),
                    2.0 * c + 6.0 * t * d,
                )
            )
        (x, dx, ddx), (y, dy, ddy) = values
        return x, y, dx, dy, ddx, ddy
