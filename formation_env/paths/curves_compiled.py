"""The curved paths' closest points, compiled: one formation's point at a time, in scalar code,
for :func:`formation_env.paths.frame._frame` (docs/paths.md, "The compiled frame and
reference").

Each function follows its numpy query step for step, so the two agree to rounding:
- the parametric curves (``random_spline``, ``figure_eight``): the nearest search sample,
  polished from the vertex of the parabola through its sampled distances by safeguarded Newton
  on d/du |r(u) − p|² = 0 between its neighbours, then the best discrete local minimum on any
  other stretch of the curve that the sampling error cannot rule out, polished too, the nearer
  winning (:meth:`ParametricPath.closest_parameter`);
- ``sinusoid``: a grid over [px − D, px + D], D a known distance to the curve, whose two best
  discrete local minima are polished, the nearer winning (:meth:`SinusoidPath.closest_x`).
The numpy queries find the nearest sample through a grid index; this code scans every sample
(a few hundred), which finds the same nearest sample and a superset of the rivals.

The inner functions take one path's rows as separate arguments — the curve's five (kind, its
scalars row, knots, their count, the spline pieces' coefficients: :func:`curve`, passed as
``*curve(f, k)``) and its samples' four (:func:`samples`) — not the family's ``FrameArrays`` nor
a tuple of rows: through the Newton polish's calls a tuple of arrays cost ~200 ns a point
(the polish itself ~55 ns).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .numerics import NEWTON_ACCEPT
from .sinusoid import MAX_GRID_LEVEL

POLYLINE, SPLINE, CIRCLE, FIGURE_EIGHT, SINUSOID = 0, 1, 2, 3, 4
"""Path kinds of a compiled family (``frame.FrameArrays.kinds``)."""

# Columns of ``FrameArrays.scalars`` (P, 10) by kind. Every kind: the reference speed.
SPEED = 0
# The parametric curves (random_spline, figure_eight):
CLOSED, PERIOD, LENGTH, MAX_CURVATURE, SAMPLE_SPACING, SIZE = 1, 2, 3, 4, 5, 6
# circle:
CENTER_X, CENTER_Y, RADIUS, SIGN = 1, 2, 3, 4
# sinusoid (its reference speed is speed_x, dx_r/dt):
AMPLITUDE, WAVENUMBER, SLOPE, OFFSET, X0 = 1, 2, 3, 4, 5
SEARCH_SPACING, MAX_SLOPE, MAX_SECOND = 6, 7, 8
SCALARS = 10

TOLERANCE = 1e-12
"""The Newton polish's bracket tolerance, relative to 1 + |u| (as ``minimise_bracketed``)."""
MAX_ITERATIONS = 100


@numba.njit(cache=True)
def wrap(angle):
    """``base.wrap_angle`` of one angle: to (−π, π]. (Not ``geometry_compiled.wrap``, which
    also lifts a rounded −π: the paths' numpy queries do not, and this matches their bits.)"""
    return math.pi - ((math.pi - angle) % (2.0 * math.pi))


@numba.njit(cache=True)
def last_at_most(values, count, x):
    """The last index i < ``count`` with values[i] <= x, or −1 (``searchsorted(side="right") −
    1`` on the first ``count`` entries, increasing)."""
    low, high = 0, count
    while low < high:
        middle = (low + high) // 2
        if values[middle] <= x:
            low = middle + 1
        else:
            high = middle
    return low - 1


@numba.njit(cache=True)
def curve(f, k):
    """Path ``k`` of the family ``f`` (``frame.FrameArrays``) as the curve functions read it:
    (kind, its scalars row, its knots, their count, its spline pieces' coefficients)."""
    return f.kinds[k], f.scalars[k], f.knots[k], f.num[k, 0], f.coefficients[k]


@numba.njit(cache=True)
def samples(f, k):
    """Path ``k``'s search samples: (their count, parameters, points, the end rays)."""
    return f.num[k, 1], f.sample_u[k], f.sample_xy[k], f.ends[k]


@numba.njit(cache=True)
def components(kind, row, knots, count, coefficients, u):
    """(x, y, x', y', x'', y'') at parameter u of a parametric curve (:func:`curve`'s five): a
    random spline's cubic piece (clamped to its end pieces) or the lemniscate x = s sin u,
    y = s sin u cos u."""
    if kind == FIGURE_EIGHT:
        return _eight_components(row[SIZE], u)
    return _spline_components(knots, count, coefficients, u)


@numba.njit(cache=True)
def _eight_components(size, u):
    sine, cosine = math.sin(u), math.cos(u)
    sine2, cosine2 = 2.0 * sine * cosine, cosine * cosine - sine * sine
    return (size * sine, 0.5 * size * sine2, size * cosine, size * cosine2, -size * sine,
            -2.0 * size * sine2)  # fmt: skip


@numba.njit(cache=True)
def _spline_components(knots, count, coefficients, u):
    piece = min(max(last_at_most(knots, count, u), 0), count - 2)
    t = u - knots[piece]
    x, dx, ddx = _cubic(coefficients, piece, 0, t)
    y, dy, ddy = _cubic(coefficients, piece, 1, t)
    return x, y, dx, dy, ddx, ddy


@numba.njit(cache=True)
def _cubic(coefficients, piece, axis, t):
    """c0 + c1 t + c2 t² + c3 t³ and its first two derivatives (``spline._components``) of
    one axis of one piece."""
    a, b = coefficients[piece, axis, 0], coefficients[piece, axis, 1]
    c, d = coefficients[piece, axis, 2], coefficients[piece, axis, 3]
    return a + t * (b + t * (c + t * d)), b + t * (2.0 * c + 3.0 * t * d), 2.0 * c + 6.0 * t * d


@numba.njit(cache=True)
def sinusoid_at(row, x):
    """(f, f', f'') at x of the sinusoid with the scalars ``row``."""
    amplitude, wavenumber, slope = row[AMPLITUDE], row[WAVENUMBER], row[SLOPE]
    phase = wavenumber * x
    sine, cosine = math.sin(phase), math.cos(phase)
    value = amplitude * sine + slope * x + row[OFFSET]
    return value, amplitude * wavenumber * cosine + slope, -amplitude * wavenumber**2 * sine


@numba.njit(cache=True)
def _distance_slopes(kind, row, knots, count, coefficients, u, px, py):
    """(g', g'') of g(u) = |r(u) − p|² / 2 on a curve (a sinusoid's u is x)."""
    if kind == SINUSOID:
        value, first, second = sinusoid_at(row, u)
        residual = value - py
        return (u - px) + residual * first, 1.0 + first * first + residual * second
    x, y, dx, dy, ddx, ddy = components(kind, row, knots, count, coefficients, u)
    rx, ry = x - px, y - py
    return dx * rx + dy * ry, dx * dx + dy * dy + ddx * rx + ddy * ry


@numba.njit(cache=True)
def _minimise(kind, row, knots, count, coefficients, px, py, x, low, high):
    """``numerics.minimise_bracketed`` for one point: g on [low, high] from x (rtsafe)."""
    for _ in range(MAX_ITERATIONS):
        slope, second = _distance_slopes(kind, row, knots, count, coefficients, x, px, py)
        if slope < 0.0:
            low = x
        if slope > 0.0:
            high = x
        inside = False
        newton = x
        if second > 0.0:
            newton = x - slope / second
            inside = low <= newton <= high
        proposal = newton if inside else 0.5 * (low + high)
        scale = 1.0 + abs(x)
        done = (
            (inside and abs(newton - x) <= NEWTON_ACCEPT * scale)
            or slope == 0.0
            or high - low <= TOLERANCE * scale
        )
        x = proposal
        if done:
            break
    return x


@numba.njit(cache=True)
def _sample_squared(xy, s, px, py):
    dx, dy = xy[s, 0] - px, xy[s, 1] - py
    return dx * dx + dy * dy


@numba.njit(cache=True)
def _polish(kind, row, knots, count, coefficients, n, u, xy, ends, px, py, sample):
    """``ParametricPath._polish`` of one point from the search sample ``sample`` of the
    curve's samples (:func:`samples`' four: their count ``n``, parameters, points, end rays)."""
    last = n - 1
    closed = row[CLOSED] != 0.0
    period = row[PERIOD]
    if closed:
        low = u[sample - 1] if sample > 0 else u[last] - period
        high = u[sample + 1] if sample < last else period
        before, after = (sample - 1) % n, (sample + 1) % n
    else:
        before, after = max(sample - 1, 0), min(sample + 1, last)
        low, high = u[before], u[after]
        for end in range(2):  # beyond an end whose sample is the nearest: the end itself
            if sample == (last if end else 0):
                along = (px - ends[end, 0, 0]) * ends[end, 1, 0]
                along += (py - ends[end, 0, 1]) * ends[end, 1, 1]
                if (along >= 0.0) if end else (along <= 0.0):
                    return u[sample]
    a = _sample_squared(xy, before, px, py)
    b = _sample_squared(xy, sample, px, py)
    d = _sample_squared(xy, after, px, py)
    curvature = a - 2.0 * b + d
    shift = min(max(0.5 * (a - d) / curvature, -1.0), 1.0) if curvature > 0.0 else 0.0
    start = u[sample] + ((high - u[sample]) if shift > 0.0 else (u[sample] - low)) * shift
    result = _minimise(kind, row, knots, count, coefficients, px, py, start, low, high)
    if closed:
        result = u[0] + (result - u[0]) % period
    return result


@numba.njit(cache=True)
def _squared_distance(kind, row, knots, count, coefficients, px, py, u):
    x, y = components(kind, row, knots, count, coefficients, u)[:2]
    return (x - px) ** 2 + (y - py) ** 2


@numba.njit(cache=True)
def closest_parameter(kind, row, knots, count, coefficients, n, u, xy, ends, px, py, squares):
    """``ParametricPath.closest_parameter`` of one finite point: the parameter of the closest
    point of a curve (:func:`curve`'s five) with its samples (:func:`samples`' four), the end
    rays excluded; ``squares`` (at least ``n``) is scratch space."""
    nearest, nearest_squared = 0, np.inf
    for s in range(n):
        value = _sample_squared(xy, s, px, py)
        squares[s] = value
        if value < nearest_squared:
            nearest, nearest_squared = s, value
    best = _polish(kind, row, knots, count, coefficients, n, u, xy, ends, px, py, nearest)
    squared = _squared_distance(kind, row, knots, count, coefficients, px, py, best)
    slack = 0.5 * row[SAMPLE_SPACING] ** 2 * (1.0 + row[MAX_CURVATURE] * math.sqrt(squared))
    within = squared + slack + 1e-12
    closed = row[CLOSED] != 0.0
    # A rival: the best discrete local minimum more than two samples from the nearest whose
    # sampled squared distance is within the sampling error of the polished one.
    rival, rival_squared = -1, np.inf
    far = 0  # samples within the slack more than two from the nearest (a loop that vectorises)
    for s in range(n):
        gap = abs(s - nearest)
        if closed:
            gap = min(gap, n - gap)
        far += (squares[s] <= within) & (gap > 2)
    for s in range(n if far else 0):
        value = squares[s]
        if value > within or value >= rival_squared:
            continue
        gap = abs(s - nearest)
        if closed:
            gap = min(gap, n - gap)
        if gap <= 2:
            continue
        before, after = s - 1, s + 1
        if closed:
            before, after = before % n, after % n
        if (before < 0 or value <= squares[before]) and (after >= n or value <= squares[after]):
            rival, rival_squared = s, value
    if rival >= 0:
        other = _polish(kind, row, knots, count, coefficients, n, u, xy, ends, px, py, rival)
        if _squared_distance(kind, row, knots, count, coefficients, px, py, other) < squared:
            best = other
    return best


@numba.njit(cache=True)
def closest_x(kind, row, knots, count, coefficients, px, py):
    """``SinusoidPath.closest_x`` of one finite point: x of the closest point of a sinusoid
    (:func:`curve`'s five; its scalars ``row`` the only ones read)."""
    slope, offset = row[SLOPE], row[OFFSET]
    foot = (px + slope * (py - offset)) / (1.0 + slope**2)
    bound = min(abs(py - sinusoid_at(row, px)[0]),
                math.hypot(px - foot, py - sinusoid_at(row, foot)[0]))  # fmt: skip
    needed = np.ceil(2.0 * bound / row[SEARCH_SPACING])  # a float: no overflow far away
    level = min(max(np.ceil(np.log2(max(needed, 1.0))), 2.0), float(MAX_GRID_LEVEL))
    cells = 2 ** int(level)
    step = 2.0 * bound / cells
    # The grid's samples i = 0 .. cells + 2 at px + step (i − 1 − cells/2); its interior
    # discrete local minima, the two best (the first of equals).
    best, best_value, second, second_value = -1, np.inf, -1, np.inf
    left = _grid_squared(row, px, py, step, cells, 0)
    centre = _grid_squared(row, px, py, step, cells, 1)
    for i in range(1, cells + 2):
        right = _grid_squared(row, px, py, step, cells, i + 1)
        if centre <= left and centre <= right:
            if centre < best_value:
                second, second_value = best, best_value
                best, best_value = i, centre
            elif centre < second_value:
                second, second_value = i, centre
        left, centre = centre, right
    max_slope, max_second = row[MAX_SLOPE], row[MAX_SECOND]
    curvature_term = bound * (1.0 + 2.0 * max_slope) * max_second
    slack = 0.5 * step**2 * (1.0 + max_slope**2 + curvature_term) + 1e-12
    x = _grid_polish(kind, row, knots, count, coefficients, px, py, step, cells, best)
    if second >= 0 and second_value <= best_value + slack:
        other = _grid_polish(kind, row, knots, count, coefficients, px, py, step, cells, second)
        first_squared = (x - px) ** 2 + (sinusoid_at(row, x)[0] - py) ** 2
        if (other - px) ** 2 + (sinusoid_at(row, other)[0] - py) ** 2 < first_squared:
            x = other
    return x


@numba.njit(cache=True)
def _grid_x(px, step, cells, i):
    return px + step * (float(i - 1) - 0.5 * cells)


@numba.njit(cache=True)
def _grid_squared(row, px, py, step, cells, i):
    x = _grid_x(px, step, cells, i)
    return (x - px) ** 2 + (sinusoid_at(row, x)[0] - py) ** 2


@numba.njit(cache=True)
def _grid_polish(kind, row, knots, count, coefficients, px, py, step, cells, i):
    """The Newton polish of the grid's local minimum ``i`` between its neighbours, from the
    vertex of the parabola through the three sampled distances."""
    before = _grid_squared(row, px, py, step, cells, i - 1)
    centre = _grid_squared(row, px, py, step, cells, i)
    after = _grid_squared(row, px, py, step, cells, i + 1)
    curvature = before - 2.0 * centre + after
    shift = 0.5 * (before - after) / curvature if curvature > 0.0 else 0.0
    start = _grid_x(px, step, cells, i) + min(max(shift, -1.0), 1.0) * step
    low, high = _grid_x(px, step, cells, i - 1), _grid_x(px, step, cells, i + 1)
    return _minimise(kind, row, knots, count, coefficients, px, py, start, low, high)
