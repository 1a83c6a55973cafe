"""Exact nearest-sample search for dense path samples, vectorised over query points.

A uniform grid of square cells covers the samples' bounding box plus a margin. Each cell keeps
the samples that can be nearest to ANY point of the cell: if the nearest sample to the cell's
centre is d away and the cell's half-diagonal is r, then for a point p of the cell the nearest
sample is within d + r of p, hence within d + 2 r of the centre. A query gathers its cell's
list (compressed rows), so the work per point is the list length, not the sample count. Points
outside the grid are compared with every sample.

The lists are built in two levels: blocks of BLOCK x BLOCK cells get their own list by the same
rule (a superset of every list of their cells), and each cell searches only its block's list.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .numerics import segment_argmin

BLOCK = 8
"""Cells per side of a construction block."""


class Candidates(NamedTuple):
    """Flat candidate samples for n query points: group i starts at starts[i]."""

    starts: np.ndarray
    """(n,) start of each point's group in the flat arrays."""
    owner: np.ndarray
    """(N,) query point of each candidate."""
    index: np.ndarray
    """(N,) sample index of each candidate."""
    squared: np.ndarray
    """(N,) squared distance from the query point to the candidate sample (m^2)."""


def _within_reach(centres: np.ndarray, samples: np.ndarray, reach: float) -> np.ndarray:
    """(C, S) mask: samples within (nearest distance + reach) of each centre."""
    distance = np.sqrt(((centres[:, None, :] - samples[None, :, :]) ** 2).sum(axis=-1))
    nearest = distance.min(axis=1, keepdims=True)
    return distance <= nearest + reach + 1e-9 * (1.0 + nearest)


class NearestSampleIndex:
    """Grid-accelerated exact nearest neighbour among ``samples`` (M, 2) (m)."""

    def __init__(self, samples: np.ndarray, cell_size: float, margin: float) -> None:
        self.samples = np.asarray(samples, dtype=float)
        low = self.samples.min(axis=0) - margin
        high = self.samples.max(axis=0) + margin
        self.origin = low
        self.cell_size = float(cell_size)
        self.shape = np.maximum(np.ceil((high - low) / self.cell_size).astype(int), 1)
        blocks = -(-self.shape // BLOCK)  # ceiling division
        cell_ids = np.arange(self.shape[0] * self.shape[1]).reshape(tuple(self.shape))
        cell_lists: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * cell_ids.size
        block_size = BLOCK * self.cell_size
        for bx in range(blocks[0]):
            for by in range(blocks[1]):
                block_centre = low + (np.array([bx, by]) + 0.5) * block_size
                reach = math.sqrt(2.0) * block_size
                in_block = np.flatnonzero(_within_reach(block_centre[None], self.samples, reach)[0])
                ids = cell_ids[bx * BLOCK : (bx + 1) * BLOCK, by * BLOCK : (by + 1) * BLOCK].ravel()
                ix, iy = np.divmod(ids, self.shape[1])
                centres = low + (np.stack([ix, iy], axis=1) + 0.5) * self.cell_size
                mask = _within_reach(centres, self.samples[in_block], math.sqrt(2.0) * cell_size)
                for row, cell in enumerate(ids):
                    cell_lists[cell] = in_block[mask[row]]
        counts = np.array([cell_list.size for cell_list in cell_lists])
        self._offsets = np.concatenate(([0], np.cumsum(counts)))
        # Points outside the grid use the list of every sample, appended after the cells' lists.
        self._everything = int(self._offsets[-1])
        self._lists = np.concatenate(cell_lists + [np.arange(self.samples.shape[0])]).astype(
            np.int64
        )
        self._list_x = self.samples[self._lists, 0].copy()
        self._list_y = self.samples[self._lists, 1].copy()

    def candidates(self, points: np.ndarray) -> Candidates:
        """Candidate samples for (n, 2) finite points; the nearest sample is always among them."""
        cell = np.floor((points - self.origin) * (1.0 / self.cell_size)).astype(np.int64)
        cx, cy = cell[:, 0], cell[:, 1]
        inside = (cx >= 0) & (cx < self.shape[0]) & (cy >= 0) & (cy < self.shape[1])
        flat_cell = cx * self.shape[1] + cy
        if inside.all():
            begin = self._offsets[flat_cell]
            lengths = self._offsets[flat_cell + 1] - begin
        else:
            flat_cell = np.where(inside, flat_cell, 0)
            begin = np.where(inside, self._offsets[flat_cell], self._everything)
            lengths = np.where(inside, self._offsets[flat_cell + 1] - begin, self.samples.shape[0])
        ends = np.cumsum(lengths)
        starts = ends - lengths
        owner = np.repeat(np.arange(points.shape[0]), lengths)
        flat = np.arange(ends[-1] if ends.size else 0) + (begin - starts)[owner]
        squared = (self._list_x[flat] - points[owner, 0]) ** 2 + (
            self._list_y[flat] - points[owner, 1]
        ) ** 2
        return Candidates(starts=starts, owner=owner, index=self._lists[flat], squared=squared)

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, Candidates]:
        """(n,) index of the nearest sample to each point, and the candidates examined."""
        found = self.candidates(points)
        return found.index[segment_argmin(found.squared, found.starts, found.owner)], found
