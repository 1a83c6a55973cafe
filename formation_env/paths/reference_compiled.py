"""The paths' time-parametrised references, compiled: :meth:`Path.reference` for a whole batch,
each formation at its own time on its own path of a compiled family (``frame.FrameArrays``), in
one call; what a tracking leader (``kanayama``) reads at every control step.

The same steps as each path's numpy ``_reference_flat`` (docs/paths.md, each path's
``reference(t)``):
- polylines: the point at arc length s = v_r t on the segment holding it (a vertex belongs to
  the segment ending there), heading that segment's, no turn;
- circle: the angle v_r t / R from the start, in the direction of travel;
- the parametric curves: s = v_r t (modulo the length of a closed curve), u(s) by Newton on the
  arc-length table from the cell's linear guess, then the curve's point, tangent and curvature
  at u; an open curve continues along its end rays;
- sinusoid: x_r = x0 + a t, θ_r = atan f'(x_r), v_r = a √(1 + f'²), ω_r = a f''/(1 + f'²).
"""

from __future__ import annotations

import math

import numba

from . import curves_compiled as curves
from .curves_compiled import CIRCLE, POLYLINE, SINUSOID
from .numerics import hermite_basis_compiled
from .parametric import NEWTON_STEPS


@numba.njit(cache=True)
def references(times, index, f, out):
    """(x_r, y_r, θ_r, v_r, ω_r) into ``out[b]`` (B, 5) for formation b at ``times[b]`` (s) on
    the path ``index[b]`` of the family ``f``."""
    for b in range(times.size):
        k, t = index[b], times[b]
        if k < 0 or k >= f.kinds.size:
            raise ValueError("references: a path index outside the family")
        kind = f.kinds[k]
        speed = f.scalars[k, curves.SPEED]
        if kind == SINUSOID:
            _sinusoid(f.scalars[k], t, out[b])
        elif kind == POLYLINE:
            arc = speed * t
            n = f.num[k, 0]
            # searchsorted(offsets, s, side="left") − 1, at least 0 (NaN sorts last)
            s, high = (n, n) if math.isnan(arc) else (0, n)
            while s < high:
                middle = (s + high) // 2
                if f.offsets[k, middle] < arc:
                    s = middle + 1
                else:
                    high = middle
            s = max(s - 1, 0)
            along = arc - f.offsets[k, s]
            out[b, 0] = f.starts[k, s, 0] + along * f.directions[k, s, 0]
            out[b, 1] = f.starts[k, s, 1] + along * f.directions[k, s, 1]
            out[b, 2], out[b, 3], out[b, 4] = f.headings[k, s], speed, 0.0
        elif kind == CIRCLE:
            row = f.scalars[k]
            radius, sign = row[curves.RADIUS], row[curves.SIGN]
            angle = sign * speed * t / radius
            out[b, 0] = row[curves.CENTER_X] + radius * math.cos(angle)
            out[b, 1] = row[curves.CENTER_Y] + radius * math.sin(angle)
            out[b, 2] = curves.wrap(angle + sign * 0.5 * math.pi)
            out[b, 3], out[b, 4] = speed, sign * speed / radius
        else:
            _curve(*curves.curve(f, k), f.table[k], f.num[k, 2], f.ends[k], speed * t, out[b])
            out[b, 3] = speed
            out[b, 4] = speed * out[b, 4]  # the curvature times v_r


@numba.njit(cache=True)
def _sinusoid(row, t, out):
    speed_x = row[curves.SPEED]
    x = row[curves.X0] + speed_x * t
    value, first, second = curves.sinusoid_at(row, x)
    out[0], out[1] = x, value
    out[2] = math.atan(first)
    out[3] = speed_x * math.hypot(1.0, first)
    out[4] = speed_x * second / (1.0 + first**2)


@numba.njit(cache=True)
def _arc(table, m, u):
    """The arc-length table (``numerics.QuinticHermite``) at u: ``table`` (4, M) holds its
    ``m`` nodes, values, first and second derivatives."""
    k = min(max(curves.last_at_most(table[0], m, u), 0), m - 2)
    h = table[0, k + 1] - table[0, k]
    h0, h1, h2, h3, h4, h5 = hermite_basis_compiled((u - table[0, k]) / h)
    return (table[1, k] * h0 + table[1, k + 1] * h3
            + h * (table[2, k] * h1 + table[2, k + 1] * h4)
            + h * h * (table[3, k] * h2 + table[3, k + 1] * h5))  # fmt: skip


@numba.njit(cache=True)
def _curve(kind, row, knots, count, coefficients, table, m, ends, arc_length, out):
    """``ParametricPath.at_arc_length`` on a curve (``curves.curve``'s five) with its
    arc-length ``table`` of ``m`` nodes and end rays ``ends``: point, heading and curvature
    into out[0, 1, 2, 4]."""
    length = row[curves.LENGTH]
    closed = row[curves.CLOSED] != 0.0
    if closed:
        arc_length = arc_length % length
    # parameter_of_arc_length: the cell's linear guess, then Newton inside the cell
    target = min(max(arc_length, 0.0), length)
    cell = min(max(curves.last_at_most(table[1], m, target), 0), m - 2)
    low, high = table[0, cell], table[0, cell + 1]
    fraction = (target - table[1, cell]) / (table[1, cell + 1] - table[1, cell])
    u = low + fraction * (high - low)
    for _ in range(NEWTON_STEPS):
        slope = curves.components(kind, row, knots, count, coefficients, u)
        u = min(max(u - (_arc(table, m, u) - target) / math.hypot(slope[2], slope[3]), low), high)
    x, y, dx, dy, ddx, ddy = curves.components(kind, row, knots, count, coefficients, u)
    speed = math.hypot(dx, dy)
    tx, ty = dx / speed, dy / speed
    bend = (dx * ddy - dy * ddx) / speed**3
    if not closed:
        for end in range(2):
            along = arc_length - length if end else arc_length
            if (along > 0.0) if end else (along < 0.0):
                x = ends[end, 0, 0] + along * ends[end, 1, 0]
                y = ends[end, 0, 1] + along * ends[end, 1, 1]
                tx, ty, bend = ends[end, 1, 0], ends[end, 1, 1], 0.0
    out[0], out[1], out[2], out[4] = x, y, curves.wrap(math.atan2(ty, tx)), bend
