"""A pool of paths with one path per formation: the training family's "leader path family".

``PathPool(paths)`` answers the same vectorised queries as a single :class:`Path`, with an extra
``index`` (B,) saying which pool entry each formation follows (``BatchSim.path_index``, drawn
at every reset from ``Randomization.paths``). A pool of one path costs nothing extra.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from . import frame as compiled
from .base import Path, PathQuery, Reference
from .reference_compiled import references
from .registry import make


class PathPool:
    """Paths (or specs for :func:`make`) indexed per formation; points are (B, 2)."""

    def __init__(self, paths: Sequence[Path | dict[str, Any] | str]) -> None:
        if len(paths) == 0:
            raise ValueError("PathPool needs at least one path")
        self.paths = [make(p) for p in paths]
        self._compiled = None  # built on the first frame() (frame.py)

    def __len__(self) -> int:
        return len(self.paths)

    def formation_index(self, index: np.ndarray | None, batch: int) -> np.ndarray:
        """(B,) int64 the pool entry each formation follows, as the compiled queries read it:
        all 0 for a pool of one path (which answers every formation, whatever ``index``
        says, as the numpy queries do) or when ``index`` is None; else ``index``, checked to
        name an entry of the pool (``ValueError`` otherwise)."""
        if index is not None and np.shape(index) != (batch,):
            raise ValueError(f"path index of shape {np.shape(index)} for {batch} formations")
        if index is None or len(self.paths) == 1:
            return np.zeros(batch, dtype=np.int64)
        return self._checked(index)

    def _checked(self, index: np.ndarray) -> np.ndarray:
        index = np.asarray(index, dtype=np.int64)
        if index.size and (index.min() < 0 or index.max() >= len(self.paths)):
            raise ValueError(
                f"path index {int(index.min())}..{int(index.max())} outside this PathPool's "
                f"[0, {len(self.paths) - 1}] ({len(self.paths)} paths): a leader given its "
                "own family of paths runs in a scenario that draws from another"
            )
        return index

    def _groups(self, index: np.ndarray | None, batch: tuple):
        if len(self.paths) == 1 or index is None:
            yield self.paths[0], slice(None)
            return
        if np.shape(index) != batch:
            raise ValueError(f"path index of shape {np.shape(index)} for formations {batch}")
        index = self._checked(index)
        for k in np.unique(index):
            yield self.paths[int(k)], np.flatnonzero(index == k)

    def query(
        self, points: np.ndarray, segment: np.ndarray | None = None, index: np.ndarray | None = None
    ) -> PathQuery:
        """Closest-point query of formation b's point (B, 2) on path ``index[b]``."""
        points = np.asarray(points, dtype=float)
        groups = list(self._groups(index, points.shape[:-1]))
        if len(groups) == 1:
            return groups[0][0].query(points, segment)
        batch = points.shape[0]
        out = PathQuery(
            lateral=np.empty(batch),
            heading=np.empty(batch),
            curvature=np.empty(batch),
            arc_length=np.empty(batch),
            segment=np.empty(batch, dtype=np.int64),
            closest=np.empty((batch, 2)),
        )
        for path, rows in groups:
            part = path.query(points[rows], None if segment is None else segment[rows])
            for name, value in part._asdict().items():
                getattr(out, name)[rows] = value
        return out

    def advance(
        self, points: np.ndarray, segment: np.ndarray, index: np.ndarray | None = None
    ) -> np.ndarray:
        """The segment-switching rule per formation (see :meth:`Path.advance`)."""
        points = np.asarray(points, dtype=float)
        segment = np.asarray(segment, dtype=np.int64)
        out = segment.copy()
        for path, rows in self._groups(index, points.shape[:-1]):
            out[rows] = path.advance(points[rows], segment[rows])
        return out

    def reference(self, t: np.ndarray, index: np.ndarray | None = None) -> Reference:
        """Time-parametrised reference at per-formation times ``t`` (B,)."""
        times = np.asarray(t, dtype=float)
        groups = list(self._groups(index, times.shape))
        if len(groups) == 1:
            return groups[0][0].reference(times)
        fields = {name: np.empty(times.shape) for name in Reference._fields}
        for path, rows in groups:
            part = path.reference(times[rows])
            for name, value in part._asdict().items():
                fields[name][rows] = value
        return Reference(**fields)

    def reference_array(self, t: np.ndarray, index: np.ndarray | None = None) -> np.ndarray:
        """(B, 5) the reference (x_r, y_r, θ_r, v_r, ω_r) at per-formation times ``t`` (B,), as
        :meth:`reference`'s fields stacked; one compiled call (``reference_compiled.py``) for a
        family of built-in paths."""
        times = np.asarray(t, dtype=float)
        if self.compiled_frame() is None or times.ndim != 1:
            ref = self.reference(times, index)
            return np.stack((ref.x, ref.y, ref.heading, ref.speed, ref.turn_rate), axis=-1)
        out = np.empty((times.size, 5))
        references(times, self.formation_index(index, times.size), self._compiled.arrays, out)
        return out

    def compiled_frame(self) -> compiled.CompiledFrame | None:
        """The family's compiled frame and reference (``frame.py``), or None when a path is of
        a class without one (a user's own ``Path`` subclass)."""
        if self._compiled is None and compiled.supports(self.paths):
            self._compiled = compiled.CompiledFrame(self.paths)
        return self._compiled

    def frame(
        self, points: np.ndarray, segment: np.ndarray, index: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What a path follower reads, (segment, lateral, heading, curvature) each (B,):
        the switch rule (:meth:`advance`), then the closest-point query on that segment.
        A family of built-in paths runs one compiled call for the whole batch (``frame.py``);
        one with a path of another class runs the numpy queries."""
        if self.compiled_frame() is not None:
            index = self.formation_index(index, len(points))
            return self._compiled.frame(points, segment, index)
        segment = self.advance(points, segment, index)
        q = self.query(points, segment, index)
        return segment, q.lateral, q.heading, q.curvature
