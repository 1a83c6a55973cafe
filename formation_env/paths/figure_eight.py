"""The ``figure_eight`` path: the lemniscate of Gerono."""

from __future__ import annotations

import math

import numpy as np

from .base import check_real
from .parametric import Components, ParametricPath

TABLE_SPACING = 0.25
"""Initial arc length between arc-length table nodes (m); the table refines itself."""


class FigureEightPath(ParametricPath):
    """x = size sin u, y = size sin u cos u for u in [0, 2 pi), starting at the origin.

    It starts at (0, 0) heading pi/4, sweeps the right lobe clockwise (right turns, negative
    curvature), crosses the origin again at u = pi heading 3 pi/4 and closes with the left lobe
    counterclockwise. Width 2 size, height size, length ~ 6.097 size, largest |curvature|
    ~ 4.79 / size. The parameter u is not arc length; the arc-length table maps it.
    """

    name = "figure_eight"
    description = "lemniscate of Gerono x = size sin u, y = size sin u cos u, u from 0"
    closed = True

    def __init__(self, size: float = 5.0, reference_speed: float = 1.0) -> None:
        """Arguments: ``size`` half-width of the eight (m, > 0), ``reference_speed`` (m/s, > 0)."""
        super().__init__(
            size=check_real(self.name, "size", size, 0.0, 1e4, low_open=True),
            reference_speed=check_real(
                self.name, "reference_speed", reference_speed, 0.0, 100.0, low_open=True
            ),
        )
        self._size = self._kwargs["size"]
        # |r'| <= size sqrt(2): initial table cells at most TABLE_SPACING long (it refines).
        longest = 2.0 * math.pi * math.sqrt(2.0) * self._size
        cells = int(np.clip(math.ceil(longest / TABLE_SPACING), 256, 4096))
        self._build(np.linspace(0.0, 2.0 * math.pi, cells + 1))

    def _components(self, u: np.ndarray) -> Components:
        size = self._size
        sine, cosine = np.sin(u), np.cos(u)
        sine2, cosine2 = 2.0 * sine * cosine, cosine * cosine - sine * sine
        return (
            size * sine,
            0.5 * size * sine2,
            size * cosine,
            size * cosine2,
            -size * sine,
            -2.0 * size * sine2,
        )
