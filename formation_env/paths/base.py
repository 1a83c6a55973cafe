"""The path interface: query results, time-parametrised references and the abstract ``Path``.

Conventions (docs/paths.md, docs/paths.md): positions in metres, angles in radians wrapped to
(-pi, pi], the lateral distance is POSITIVE when the point lies LEFT of the direction of travel,
the curvature is POSITIVE when the path turns left. Every query is vectorised over any leading
dimensions: points have shape (..., 2), results have shape (...,) or (..., 2).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, NamedTuple

import numpy as np


class PathQuery(NamedTuple):
    """What a path says about query points of shape (..., 2)."""

    lateral: np.ndarray
    """(...,) signed distance from the path, positive when the point is left of the path (m)."""
    heading: np.ndarray
    """(...,) tangent heading at the closest path point, in (-pi, pi] (rad)."""
    curvature: np.ndarray
    """(...,) signed curvature at the closest point, positive when turning left (1/m)."""
    arc_length: np.ndarray
    """(...,) arc length of the closest point from the path's start (m)."""
    segment: np.ndarray
    """(...,) int64 index of the segment the query used (0 for single-segment paths)."""
    closest: np.ndarray
    """(..., 2) the closest path point (m)."""


class Reference(NamedTuple):
    """A time-parametrised reference point; every field has the shape of the times t."""

    x: np.ndarray
    """Reference x (m)."""
    y: np.ndarray
    """Reference y (m)."""
    heading: np.ndarray
    """Direction of d(x, y)/dt, in (-pi, pi] (rad)."""
    speed: np.ndarray
    """|d(x, y)/dt| (m/s)."""
    turn_rate: np.ndarray
    """d(heading)/dt (rad/s)."""


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to (-pi, pi] (rad)."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)


def _range_text(low: float, high: float, low_open: bool, high_open: bool) -> str:
    return f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"


def check_real(
    path: str,
    field: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming the field and allowed range."""
    allowed = _range_text(low, high, low_open or low == -math.inf, high_open or high == math.inf)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(
            f"{path}.{field} = {value!r} must be a finite real number in the allowed range "
            f"{allowed}"
        )
    number = float(value)
    inside = (number > low if low_open else number >= low) and (
        number < high if high_open else number <= high
    )
    if not (math.isfinite(number) and inside):
        raise ValueError(f"{path}.{field} = {value!r} is outside the allowed range {allowed}")
    return number


def check_int(path: str, field: str, value: Any, low: int, high: int) -> int:
    """Return ``value`` as an int in [low, high], or raise ``ValueError`` naming the field."""
    integral = isinstance(value, (int, np.integer)) or (
        isinstance(value, (float, np.floating)) and math.isfinite(value) and value == int(value)
    )
    if isinstance(value, (bool, np.bool_)) or not integral or not low <= int(value) <= high:
        raise ValueError(
            f"{path}.{field} = {value!r} must be an integer in the allowed range [{low}, {high}]"
        )
    return int(value)


def check_bool(path: str, field: str, value: Any) -> bool:
    """Return ``value`` as a bool, or raise ``ValueError`` naming the field."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{path}.{field} = {value!r} must be a bool (True or False)")
    return bool(value)


class Path(ABC):
    """A leader reference path in the plane.

    Subclasses set ``name`` and ``description``, store their validated constructor arguments in
    ``self._kwargs`` (so that ``make(path.to_dict())`` rebuilds an equal path) and implement the
    flat (n, 2) kernels ``_query_flat``, ``_reference_flat`` and ``_sample``.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    num_segments: int = 1
    """Number of segments; only piecewise paths (``l_shape``) have more than one."""
    closed: bool = False
    """True when the path is a loop (its arc length wraps at ``length``)."""
    length: float = math.inf
    """Length of the defining part of the path (m): the loop length of a closed path, the
    spline length of ``random_spline``, ``math.inf`` for paths that are infinite by definition."""

    def __init__(self, **kwargs: Any) -> None:
        self._kwargs = dict(kwargs)

    # --- public, vectorised interface ----------------------------------------------------------
    def query(self, points: np.ndarray, segment: np.ndarray | int | None = None) -> PathQuery:
        """Closest-point query for points of shape (..., 2) (m).

        ``segment`` (int array broadcastable to ``points.shape[:-1]``) makes piecewise paths
        answer with respect to that segment's own infinite line; ``None`` picks the nearest
        segment. Points with a NaN or inf coordinate get NaN results (segment as chosen or 0).
        """
        flat, lead = self._flatten(points)
        segments = None if segment is None else self._segments(segment, lead)
        finite = np.isfinite(flat).all(axis=1)
        safe = flat if finite.all() else np.where(finite[:, None], flat, 0.0)
        result = self._query_flat(safe, segments)
        if not finite.all():
            result = result._replace(
                **{
                    key: np.where(finite if key != "closest" else finite[:, None], value, np.nan)
                    for key, value in result._asdict().items()
                    if key != "segment"
                }
            )
        return PathQuery(
            lateral=result.lateral.reshape(lead),
            heading=result.heading.reshape(lead),
            curvature=result.curvature.reshape(lead),
            arc_length=result.arc_length.reshape(lead),
            segment=result.segment.astype(np.int64).reshape(lead),
            closest=result.closest.reshape(lead + (2,)),
        )

    def advance(self, points: np.ndarray, segment: np.ndarray | int) -> np.ndarray:
        """The segment-switching rule: (...,) int64 segment indices after this step.

        For piecewise paths, ``segment + 1`` where the point's projection onto the current
        segment has passed that segment's end (never beyond the last segment), else unchanged.
        Single-segment paths return the input (broadcast to ``points.shape[:-1]``) unchanged.
        """
        flat, lead = self._flatten(points)
        segments = self._segments(segment, lead)
        if self.num_segments > 1:
            finite = np.isfinite(flat).all(axis=1)
            moved = self._advance_flat(np.where(finite[:, None], flat, 0.0), segments)
            segments = np.where(finite, moved, segments)
        return segments.reshape(lead)

    def reference(self, t: np.ndarray | float) -> Reference:
        """The time-parametrised reference at times ``t`` (s), any shape."""
        times = np.asarray(t, dtype=float)
        result = self._reference_flat(times.reshape(-1))
        return Reference(*(np.asarray(field, dtype=float).reshape(times.shape) for field in result))

    def sample(self, num: int = 500, *, length: float | None = None) -> np.ndarray:
        """(num, 2) points along the path for plotting (m).

        Equally spaced in arc length from the start over ``length`` metres; by default one lap of
        a closed path, the whole spline of ``random_spline`` and a path-specific stretch of the
        infinite paths (docs/paths.md).
        """
        num = check_int(self.name, "sample.num", num, 2, 10**7)
        if length is not None:
            length = check_real(self.name, "sample.length", length, 0.0, low_open=True)
        return self._sample(num, length)

    def to_dict(self) -> dict[str, Any]:
        """``{"name": ..., **constructor kwargs}``; ``make(path.to_dict())`` rebuilds it."""
        return {"name": self.name, **self._kwargs}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Path) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.to_dict().items())))

    def __repr__(self) -> str:
        arguments = ", ".join(f"{key}={value!r}" for key, value in self._kwargs.items())
        return f"{type(self).__name__}({arguments})"

    # --- helpers for subclasses ------------------------------------------------------------------
    @staticmethod
    def _flatten(points: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        array = np.asarray(points, dtype=float)
        if array.ndim < 1 or array.shape[-1] != 2:
            raise ValueError(f"points must have shape (..., 2), got {array.shape}")
        return array.reshape(-1, 2), array.shape[:-1]

    def _segments(self, segment: np.ndarray | int, lead: tuple[int, ...]) -> np.ndarray:
        array = np.asarray(segment)
        if array.dtype.kind not in "iu":
            raise ValueError(f"segment must hold integers, got dtype {array.dtype}")
        try:
            array = np.broadcast_to(array, lead)
        except ValueError:
            raise ValueError(
                f"segment of shape {array.shape} does not broadcast to the points' {lead}"
            ) from None
        flat = array.astype(np.int64).reshape(-1)
        if flat.size and (flat.min() < 0 or flat.max() >= self.num_segments):
            raise ValueError(
                f"segment indices must lie in [0, {self.num_segments - 1}] for {self.name!r}"
            )
        return flat.copy()

    def _advance_flat(self, points: np.ndarray, segment: np.ndarray) -> np.ndarray:
        return segment

    @abstractmethod
    def _query_flat(self, points: np.ndarray, segment: np.ndarray | None) -> PathQuery:
        """Query (n, 2) finite points; ``segment`` is (n,) int64 or None."""

    @abstractmethod
    def _reference_flat(self, times: np.ndarray) -> Reference:
        """Reference at (n,) times."""

    @abstractmethod
    def _sample(self, num: int, length: float | None) -> np.ndarray:
        """(num, 2) plotting points."""
