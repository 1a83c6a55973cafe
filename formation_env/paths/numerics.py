"""Numerical kernels shared by the curved paths (numpy only, all vectorised).

- ``interval_integrals``, ``cell_integrals``: Gauss-Legendre quadrature of a smooth
  integrand over many intervals at once.
- ``QuinticHermite``: C2 piecewise-quintic interpolation from values and two derivatives, used
  for the arc-length tables (error ~ h^6 |s^(6)| / 46080 per cell).
- ``minimise_bracketed``: safeguarded Newton minimisation of 1-D functions, one per point.
- ``segment_argmin``: argmin over variable-length groups of a flat array.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np

GAUSS_ORDER = 8
"""Gauss-Legendre nodes per cell: exact for polynomials of degree 15."""
NEWTON_ACCEPT = 1e-9
"""A Newton step shorter than this (relative to 1 + |x|) is taken as the last one."""


def interval_integrals(
    integrand: Callable[[np.ndarray], np.ndarray],
    left: np.ndarray,
    right: np.ndarray,
    order: int = GAUSS_ORDER,
) -> np.ndarray:
    """(M,) Gauss-Legendre integrals of a vectorised ``integrand`` over [left[k], right[k]]."""
    nodes, weights = np.polynomial.legendre.leggauss(order)
    left, right = np.asarray(left, dtype=float)[:, None], np.asarray(right, dtype=float)[:, None]
    half = 0.5 * (right - left)
    values = integrand((0.5 * (left + right) + half * nodes).reshape(-1)).reshape(-1, order)
    return (values @ weights) * half[:, 0]


def cell_integrals(
    integrand: Callable[[np.ndarray], np.ndarray], edges: np.ndarray, order: int = GAUSS_ORDER
) -> np.ndarray:
    """(M,) integrals of ``integrand`` over the cells [edges[k], edges[k+1]] of (M+1,) edges."""
    return interval_integrals(integrand, edges[:-1], edges[1:], order)


def hermite_basis(t: Any) -> tuple:
    """The six quintic Hermite basis polynomials on [0, 1] at t (a float or an array): value,
    first and second derivative at 0 (h0, h1, h2) and at 1 (h3, h4, h5). The same arithmetic
    compiled is :data:`hermite_basis_compiled` (the compiled arc-length table's)."""
    t2 = t * t
    t3 = t2 * t
    h3 = t3 * (10.0 + t * (-15.0 + 6.0 * t))
    h0 = 1.0 - h3
    h1 = t + t3 * (-6.0 + t * (8.0 - 3.0 * t))
    h2 = 0.5 * t2 + t3 * (-1.5 + t * (1.5 - 0.5 * t))
    h4 = t3 * (-4.0 + t * (7.0 - 3.0 * t))
    h5 = t3 * (0.5 + t * (-1.0 + 0.5 * t))
    return h0, h1, h2, h3, h4, h5


hermite_basis_compiled = numba.njit(cache=True)(hermite_basis)


class QuinticHermite:
    """Piecewise quintic Hermite interpolant through (nodes, values, first, second derivatives).

    ``nodes`` (M+1,) strictly increasing; outside [nodes[0], nodes[-1]] the end cells extrapolate.
    """

    def __init__(
        self, nodes: np.ndarray, values: np.ndarray, first: np.ndarray, second: np.ndarray
    ) -> None:
        self.nodes = np.asarray(nodes, dtype=float)
        self.values = np.asarray(values, dtype=float)
        self.first = np.asarray(first, dtype=float)
        self.second = np.asarray(second, dtype=float)
        self.widths = np.diff(self.nodes)

    def cell(self, x: np.ndarray) -> np.ndarray:
        """(n,) index of the cell holding each x (clipped to the end cells)."""
        index = np.searchsorted(self.nodes, x, side="right") - 1
        return np.clip(index, 0, self.widths.size - 1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        k = self.cell(x)
        h = self.widths[k]
        t = (x - self.nodes[k]) / h
        h0, h1, h2, h3, h4, h5 = hermite_basis(t)
        return (
            self.values[k] * h0
            + self.values[k + 1] * h3
            + h * (self.first[k] * h1 + self.first[k + 1] * h4)
            + h * h * (self.second[k] * h2 + self.second[k + 1] * h5)
        )


def minimise_bracketed(
    derivatives: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    start: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    tolerance: float = 1e-12,
    max_iterations: int = 100,
) -> np.ndarray:
    """Minimise n independent smooth 1-D functions g_i on [low_i, high_i] from ``start``.

    ``derivatives(x, index)`` returns (g', g'') at x for the functions ``index`` (the still
    active subset). Each step is Newton's when g'' > 0 and the step stays inside the bracket, a
    bisection otherwise; the bracket shrinks toward the descent side of g' (rtsafe).

    Converged when g' = 0, when the bracket is narrower than ``tolerance * (1 + |x|)``, or when
    a Newton step is shorter than ``NEWTON_ACCEPT * (1 + |x|)``: that step is taken and, the
    convergence being quadratic, leaves an error of order C 1e-18 (C = |g^(3)| / (2 g^(2))),
    far below ``tolerance``. Returns the (n,) minimisers.
    """
    result = np.array(start, dtype=float)
    x = result.copy()
    low = np.array(low, dtype=float)
    high = np.array(high, dtype=float)
    index = np.arange(x.size)
    for _ in range(max_iterations):
        if index.size == 0:
            break
        slope, second = derivatives(x, index)
        low = np.where(slope < 0.0, x, low)
        high = np.where(slope > 0.0, x, high)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = x - slope / second
        inside = (second > 0.0) & (newton >= low) & (newton <= high)
        proposal = np.where(inside, newton, 0.5 * (low + high))
        scale = 1.0 + np.abs(x)
        # Judge convergence by Newton's step, not by the proposal, so that a root sitting on a
        # bracket end is accepted rather than bisected toward forever.
        done = (
            (inside & (np.abs(newton - x) <= NEWTON_ACCEPT * scale))
            | (slope == 0.0)
            | (high - low <= tolerance * scale)
        )
        x = proposal
        if done.any():
            result[index[done]] = x[done]
            keep = ~done
            x, low, high, index = x[keep], low[keep], high[keep], index[keep]
    result[index] = x
    return result


def segment_argmin(
    values: np.ndarray, starts: np.ndarray, owner: np.ndarray | None = None
) -> np.ndarray:
    """Flat index of the first minimum of each group.

    ``values`` (N,) is the concatenation of non-empty groups starting at ``starts`` (G,)
    (increasing, starts[0] = 0); ``owner`` (N,), the group of each value, may be passed to save
    recomputing it. Returns (G,) indices into ``values``.
    """
    if owner is None:
        owner = np.repeat(np.arange(starts.size), np.diff(np.append(starts, values.size)))
    minima = np.minimum.reduceat(values, starts)
    hits = np.flatnonzero(values == minima[owner])
    first = np.ones(hits.size, dtype=bool)
    first[1:] = owner[hits[1:]] != owner[hits[:-1]]
    return hits[first]
