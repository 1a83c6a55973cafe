"""Tests of formation_env.paths: closed forms, brute-force closest points, references, API."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import quad
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq, minimize_scalar

from formation_env.paths import (
    CirclePath,
    FigureEightPath,
    LShapePath,
    Path,
    PathQuery,
    RandomSplinePath,
    Reference,
    SinusoidPath,
    StraightPath,
    available,
    make,
    wrap_angle,
)

NAMES = ["l_shape", "sinusoid", "straight", "circle", "figure_eight", "random_spline"]


@pytest.fixture
def generator() -> np.random.Generator:
    return np.random.default_rng(20240611)


def angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(wrap_angle(np.asarray(a) - np.asarray(b)))


# --- registry and API ---------------------------------------------------------------------------
def test_available_lists_every_path_with_a_description() -> None:
    paths = available()
    assert sorted(paths) == sorted(NAMES)
    assert all(isinstance(text, str) and text for text in paths.values())


@pytest.mark.parametrize("name", NAMES)
def test_make_by_name_and_round_trip(name: str) -> None:
    path = make(name)
    assert isinstance(path, Path) and path.name == name
    assert path.to_dict()["name"] == name
    rebuilt = make(path.to_dict())
    assert rebuilt == path and rebuilt.to_dict() == path.to_dict()
    points = np.array([[1.0, 2.0], [3.0, -1.0], [-2.0, 0.5]])
    for field, a, b in zip(
        PathQuery._fields, path.query(points), rebuilt.query(points), strict=True
    ):
        assert_array_equal(a, b, err_msg=field)


@pytest.mark.parametrize(
    "spec",
    [
        {"name": "circle", "radius": 2.5, "counterclockwise": False, "center_x": 1.0},
        {"name": "random_spline", "seed": 7, "num_waypoints": 5, "max_turn": 1.0},
        {"name": "sinusoid", "amplitude": 2.0, "wavenumber": 1.0, "x0": -1.0},
        {"name": "l_shape", "corner": 4.0, "reference_speed": 1.0},
        {"name": "straight", "heading": 1.0, "x0": 2.0},
        {"name": "figure_eight", "size": 2.0},
    ],
)
def test_round_trip_with_non_default_arguments(spec: dict) -> None:
    path = make(spec)
    assert path.to_dict() == {**make(spec["name"]).to_dict(), **spec}
    assert make(path.to_dict()) == path
    assert path != make(spec["name"])


def test_make_rejects_unknown_names_and_keywords() -> None:
    with pytest.raises(ValueError, match="l_shape") as info:
        make("spiral")
    assert "spiral" in str(info.value) and "figure_eight" in str(info.value)
    with pytest.raises(ValueError, match="radius") as info:
        make({"name": "circle", "radiu": 5.0})
    assert "radiu'" in str(info.value)
    with pytest.raises(ValueError, match="name"):
        make({"radius": 5.0})


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"name": "circle", "radius": -1.0}, "radius"),
        ({"name": "circle", "radius": float("nan")}, "radius"),
        ({"name": "circle", "counterclockwise": "yes"}, "counterclockwise"),
        ({"name": "l_shape", "corner": 0.0}, "corner"),
        ({"name": "l_shape", "reference_speed": -2.5}, "reference_speed"),
        ({"name": "sinusoid", "wavenumber": 0.0}, "wavenumber"),
        ({"name": "sinusoid", "speed_x": -0.5}, "speed_x"),
        ({"name": "sinusoid", "amplitude": "one"}, "amplitude"),
        ({"name": "straight", "heading": float("inf")}, "heading"),
        ({"name": "figure_eight", "size": 0.0}, "size"),
        ({"name": "random_spline", "num_waypoints": 1}, "num_waypoints"),
        ({"name": "random_spline", "seed": -1}, "seed"),
        ({"name": "random_spline", "seed": 1.5}, "seed"),
        ({"name": "random_spline", "max_turn": 2.0}, "max_turn"),
        ({"name": "random_spline", "spacing": 0.0}, "spacing"),
    ],
)
def test_bad_values_name_the_field_and_range(spec: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field) as info:
        make(spec)
    assert "allowed range" in str(info.value) or "bool" in str(info.value)


@pytest.mark.parametrize("name", NAMES)
def test_batched_query_equals_per_point_queries(name: str, generator) -> None:
    path = make(name)
    points = generator.uniform(-3.0, 12.0, size=(3, 4, 2))
    batched = path.query(points)
    for field in PathQuery._fields:
        expected_shape = (3, 4, 2) if field == "closest" else (3, 4)
        assert getattr(batched, field).shape == expected_shape
    assert batched.segment.dtype == np.int64
    for i in range(3):
        for j in range(4):
            single = path.query(points[i, j])
            for field, a, b in zip(PathQuery._fields, batched, single, strict=True):
                assert_allclose(a[i, j], b, rtol=0, atol=1e-12, err_msg=field)


def test_batched_query_with_explicit_segments_broadcasts(generator) -> None:
    path = make("l_shape")
    points = generator.uniform(-3.0, 12.0, size=(3, 4, 2))
    segments = generator.integers(0, 2, size=(3, 4))
    batched = path.query(points, segments)
    assert_array_equal(batched.segment, segments)
    for i in range(3):
        for j in range(4):
            single = path.query(points[i, j], segments[i, j])
            assert_allclose(batched.lateral[i, j], single.lateral, atol=0)
    column = path.query(points, np.array([0, 1, 1, 0]))  # broadcast over the last axis
    assert_array_equal(column.segment, np.broadcast_to([0, 1, 1, 0], (3, 4)))
    with pytest.raises(ValueError, match="segment"):
        path.query(points, 2)


@pytest.mark.parametrize("name", NAMES)
def test_non_finite_points_give_nan_without_raising(name: str) -> None:
    result = make(name).query(np.array([[np.nan, 0.0], [1.0, 0.5], [np.inf, 2.0]]))
    assert np.isnan(result.lateral[[0, 2]]).all() and np.isnan(result.closest[0]).all()
    assert np.isfinite(result.lateral[1]) and np.isfinite(result.closest[1]).all()


@pytest.mark.parametrize("name", NAMES)
def test_sample_lies_on_the_path(name: str) -> None:
    path = make(name)
    points = path.sample(300)
    assert points.shape == (300, 2)
    assert_allclose(path.query(points).lateral, 0.0, atol=1e-6)
    assert path.sample(7, length=3.0).shape == (7, 2)


@pytest.mark.parametrize("name", ["sinusoid", "straight", "circle", "figure_eight"])
def test_single_segment_advance_returns_the_input(name: str, generator) -> None:
    path = make(name)
    points = generator.uniform(-5, 5, size=(5, 2))
    assert_array_equal(path.advance(points, np.zeros(5, dtype=int)), np.zeros(5))
    assert path.advance(points, 0).shape == (5,)


# --- straight -----------------------------------------------------------------------------------
def test_straight_matches_closed_form(generator) -> None:
    x0, y0, heading = 1.0, -2.0, 2.5
    path = StraightPath(x0=x0, y0=y0, heading=heading)
    points = generator.uniform(-10.0, 10.0, size=(200, 2))
    direction = np.array([math.cos(heading), math.sin(heading)])
    relative = points - [x0, y0]
    along = relative @ direction
    result = path.query(points)
    assert_allclose(result.lateral, direction[0] * relative[:, 1] - direction[1] * relative[:, 0])
    assert_allclose(result.arc_length, along, atol=1e-12)
    assert_allclose(result.closest, [x0, y0] + along[:, None] * direction, atol=1e-12)
    assert_allclose(result.heading, heading)
    assert_array_equal(result.curvature, 0.0)
    # A point one metre to the LEFT of the direction of travel has lateral +1.
    left = np.array([x0, y0]) + 3.0 * direction + [-direction[1], direction[0]]
    assert_allclose(path.query(left).lateral, 1.0)


# --- circle -------------------------------------------------------------------------------------
@pytest.mark.parametrize("counterclockwise", [True, False])
def test_circle_matches_closed_form(counterclockwise: bool, generator) -> None:
    centre, radius = np.array([1.0, 2.0]), 3.0
    path = CirclePath(center_x=1.0, center_y=2.0, radius=radius, counterclockwise=counterclockwise)
    points = centre + generator.uniform(-8.0, 8.0, size=(300, 2))
    relative = points - centre
    distance = np.hypot(relative[:, 0], relative[:, 1])
    angle = np.arctan2(relative[:, 1], relative[:, 0])
    sign = 1.0 if counterclockwise else -1.0
    result = path.query(points)
    assert_allclose(result.lateral, sign * (radius - distance), atol=1e-12)
    assert_allclose(result.curvature, sign / radius)
    assert angle_difference(result.heading, angle + sign * math.pi / 2).max() < 1e-12
    assert_allclose(result.arc_length, radius * np.mod(sign * angle, 2 * math.pi), atol=1e-12)
    assert_allclose(result.closest, centre + radius * relative / distance[:, None], atol=1e-12)
    inside = path.query(centre + [0.0, 1.0])  # inside is left of travel only counterclockwise
    assert inside.lateral == pytest.approx(sign * 2.0)
    start = path.reference(0.0)
    assert (start.x, start.y) == pytest.approx((4.0, 2.0))


# --- l_shape ------------------------------------------------------------------------------------
def test_l_shape_segments_match_closed_form(generator) -> None:
    corner = 10.0
    path = LShapePath()
    points = generator.uniform(-5.0, 15.0, size=(200, 2))
    x, y = points[:, 0], points[:, 1]
    first = path.query(points, 0)
    assert_allclose(first.lateral, y)
    assert_allclose(first.arc_length, x)
    assert_allclose(first.closest, np.stack([x, 0 * x], axis=1))
    assert_array_equal(first.heading, 0.0)
    second = path.query(points, 1)
    assert_allclose(second.lateral, corner - x)  # left of +y is smaller x
    assert_allclose(second.arc_length, corner + y)
    assert_allclose(second.closest, np.stack([0 * x + corner, y], axis=1))
    assert_allclose(second.heading, math.pi / 2)
    assert_array_equal(second.curvature, 0.0)
    assert_array_equal(first.segment, 0) and assert_array_equal(second.segment, 1)


def test_l_shape_nearest_segment_choice(generator) -> None:
    corner = 10.0
    path = LShapePath(corner=corner)
    points = generator.uniform(-5.0, 15.0, size=(2000, 2))
    x, y = points[:, 0], points[:, 1]
    to_first = np.where(x <= corner, np.abs(y), np.hypot(x - corner, y))  # ray y = 0, x <= c
    to_second = np.where(y >= 0, np.abs(x - corner), np.hypot(x - corner, y))  # ray x = c, y >= 0
    expected = np.where((to_second < to_first) | ((to_second == to_first) & (x > corner)), 1, 0)
    result = path.query(points)
    assert_array_equal(result.segment, expected)
    assert_allclose(result.lateral, np.where(expected == 1, corner - x, y))
    again = path.query(points, result.segment)  # the answer is for the chosen segment's line
    for field, a, b in zip(PathQuery._fields, result, again, strict=True):
        assert_array_equal(a, b, err_msg=field)
    cases = {(5.0, 1.0): 0, (11.0, 3.0): 1, (12.0, -3.0): 1, (9.0, 0.5): 0, (9.5, 3.0): 1}
    cases |= {(-5.0, 5.0): 0, (10.0, 0.0): 0, (9.0, 1.0): 0}  # (9, 1): a tie before the corner
    for point, segment in cases.items():
        assert path.query(np.array(point)).segment == segment, point


def test_l_shape_advance_switches_exactly_when_x_passes_the_corner() -> None:
    path = LShapePath(corner=10.0)
    x = np.array([9.0, 10.0 - 1e-9, 10.0, 10.0 + 1e-9, 12.0, 10.0 + 1e-9])
    points = np.stack([x, np.array([0.0, 0.3, -0.2, 0.0, -1.0, 4.0])], axis=1)
    after = path.advance(points, np.array([0, 0, 0, 0, 0, 1]))
    assert_array_equal(after, [0, 0, 0, 1, 1, 1])
    assert after.dtype == np.int64
    # Capped at the last segment; segment 1 never goes back.
    assert_array_equal(path.advance(np.array([[50.0, 50.0], [0.0, 0.0]]), 1), [1, 1])
    assert path.advance(np.array([[10.5, 0.0]]).reshape(1, 1, 2), 0).shape == (1, 1)


def test_l_shape_reference_follows_both_legs() -> None:
    path = LShapePath(corner=10.0, reference_speed=2.5)
    result = path.reference(np.array([0.0, 2.0, 4.0, 6.0]))
    assert_allclose(result.x, [0.0, 5.0, 10.0, 10.0])
    assert_allclose(result.y, [0.0, 0.0, 0.0, 5.0])
    assert_allclose(result.heading, [0.0, 0.0, 0.0, math.pi / 2])
    assert_allclose(result.speed, 2.5)
    assert_array_equal(result.turn_rate, 0.0)


# --- brute force references for the curved paths ------------------------------------------------
def brute_force_closest(curve, low: float, high: float, point: np.ndarray, count: int = 20001):
    """Global closest parameter of a curve on [low, high] and the runner-up local distance.

    ``curve(u)`` returns (x, y, dx/du, dy/du). A dense grid finds the discrete local minima;
    minimize_scalar polishes the best three and brentq then solves d|r - p|^2/du = 0 next to
    each (minimize_scalar alone stops at ~1e-7 in u: the squared distance is flat there).
    """

    def squared(u: float) -> float:
        x, y, _, _ = curve(u)
        return (x - point[0]) ** 2 + (y - point[1]) ** 2

    def slope(u: float) -> float:
        x, y, dx, dy = curve(u)
        return (x - point[0]) * dx + (y - point[1]) * dy

    grid = np.linspace(low, high, count)
    xs, ys, _, _ = curve(grid)
    values = (xs - point[0]) ** 2 + (ys - point[1]) ** 2
    interior = np.flatnonzero((values[1:-1] <= values[:-2]) & (values[1:-1] <= values[2:])) + 1
    ends = [k for k in (0, count - 1) if values[k] <= values[1 if k == 0 else count - 2]]
    minima = sorted(list(interior) + ends, key=lambda k: values[k])[:3]
    spacing = grid[1] - grid[0]
    polished = []
    for k in minima:
        bounds = (grid[max(k - 1, 0)], grid[min(k + 1, count - 1)])
        found = minimize_scalar(squared, bounds=bounds, method="bounded", options={"xatol": 1e-13})
        u = found.x
        left, right = max(u - spacing, low), min(u + spacing, high)
        if slope(left) < 0 < slope(right):
            u = brentq(slope, left, right, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        polished.append((math.sqrt(squared(u)), u))
    polished.sort()
    runner_up = polished[1][0] if len(polished) > 1 else math.inf
    return polished[0][1], polished[0][0], runner_up


def check_against_brute_force(path: Path, curve, low: float, high: float, points: np.ndarray):
    result = path.query(points)
    checked = 0
    for k, point in enumerate(points):
        u, distance, runner_up = brute_force_closest(curve, low, high, point)
        if runner_up - distance < 1e-6:
            continue  # two (nearly) equidistant path points: either answer is right
        checked += 1
        assert abs(abs(result.lateral[k]) - distance) < 1e-9, (point, distance)
        assert_allclose(result.closest[k], curve(u)[:2], atol=1e-7, err_msg=str(point))
    assert checked >= 0.9 * len(points)
    return result


def piecewise_quad(function, low: float, high: float, piece: float) -> float:
    """Signed integral from low to high by quad over pieces at most ``piece`` long.

    One quad call over many wavelengths of an oscillating integrand loses ~1e-9 (and warns).
    """
    edges = np.linspace(low, high, max(2, math.ceil(abs(high - low) / piece) + 1))
    return sum(
        quad(function, a, b, epsabs=1e-13, epsrel=1e-13)[0]
        for a, b in zip(edges[:-1], edges[1:], strict=True)
    )


def sinusoid_function(amplitude: float, wavenumber: float, slope: float, offset: float):
    def curve(x):
        value = amplitude * np.sin(wavenumber * x) + slope * x + offset
        return x, value, np.ones_like(x), amplitude * wavenumber * np.cos(wavenumber * x) + slope

    return curve


@pytest.mark.parametrize(
    "kwargs", [{}, {"amplitude": 2.0, "wavenumber": 1.5, "slope": -0.3, "offset": 0.0}]
)
def test_sinusoid_closest_points_match_brute_force(kwargs: dict, generator) -> None:
    path = SinusoidPath(**kwargs)
    parameters = {"amplitude": 1.0, "wavenumber": 0.5, "slope": 0.5, "offset": 1.0} | kwargs
    curve = sinusoid_function(**parameters)
    x = generator.uniform(-10.0, 30.0, 150)
    points = np.stack([x, curve(x)[1] + generator.uniform(-3.0, 3.0, 150)], axis=1)
    points[:5] = [[3.0, 2.0], [0.0, 0.0], [10.0, 20.0], [25.0, -5.0], [4.0, 3.0]]
    check_against_brute_force(path, curve, -25.0, 50.0, points)


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"amplitude": 5.0, "wavenumber": 3.0, "slope": -0.2, "offset": 0.0, "x0": -2.0}],
)
def test_sinusoid_arc_length_heading_curvature_match_closed_forms(kwargs: dict, generator) -> None:
    parameters = {"amplitude": 1.0, "wavenumber": 0.5, "slope": 0.5, "offset": 1.0, "x0": 3.0}
    parameters |= kwargs
    path = SinusoidPath(**parameters)
    amplitude, wavenumber, slope, offset, x0 = parameters.values()

    def derivative(x):
        return amplitude * wavenumber * np.cos(wavenumber * x) + slope

    x = np.concatenate([generator.uniform(-20.0, 60.0, 40), [x0, x0 + 1e-3, 300.0]])
    value = amplitude * np.sin(wavenumber * x) + slope * x + offset
    first = derivative(x)
    second = -amplitude * wavenumber**2 * np.sin(wavenumber * x)
    # Offset each curve point along its left normal by less than the radius of curvature.
    smallest_radius = 1.0 / (abs(amplitude) * wavenumber**2)
    offsets = generator.uniform(-0.5, 0.5, x.size) * min(1.0, smallest_radius)
    normal = np.stack([-first, np.ones_like(first)], axis=1) / np.hypot(1, first)[:, None]
    points = np.stack([x, value], axis=1) + offsets[:, None] * normal
    result = path.query(points)
    assert_allclose(result.closest, np.stack([x, value], axis=1), atol=1e-9)
    assert_allclose(result.lateral, offsets, atol=1e-9)
    assert_allclose(result.heading, np.arctan(first), atol=1e-9)
    assert_allclose(result.curvature, second / (1 + first**2) ** 1.5, atol=1e-9)
    piece = math.pi / (4 * wavenumber)  # an eighth of a wavelength
    expected = [piecewise_quad(lambda s: math.hypot(1, derivative(s)), x0, xi, piece) for xi in x]
    assert_allclose(result.arc_length, expected, rtol=1e-12, atol=1e-10)


def test_sinusoid_near_ties_pick_the_nearer_branch() -> None:
    """Above a trough, beyond its radius of curvature, the two flanks are almost equally near.

    The exact ties are found by brentq on the difference of the two flanks' distances (the
    slope makes the curve asymmetric), then moved 1e-4 m or less to either side.
    """
    amplitude, wavenumber, slope = 2.0, 1.0, 0.3
    path = SinusoidPath(amplitude=amplitude, wavenumber=wavenumber, slope=slope, offset=0.0)
    curve = sinusoid_function(amplitude, wavenumber, slope, 0.0)
    trough = 2 * math.pi - math.acos(-slope / (amplitude * wavenumber))

    def flank_distance(point: np.ndarray, low: float, high: float) -> float:
        return brute_force_closest(curve, low, high, point, count=2001)[1]

    points, nearer_flank = [], []
    radius = 1.0 / (
        amplitude * wavenumber**2 * math.sqrt(1.0 - (slope / (amplitude * wavenumber)) ** 2)
    )
    for height_above, shift in [(0.8, 1e-4), (1.2, -1e-4), (1.8, 3e-5), (2.5, -3e-5), (3.0, 1e-5)]:
        assert height_above > radius
        height = curve(trough)[1] + height_above

        def imbalance(x: float, height: float = height) -> float:
            point = np.array([x, height])
            left = flank_distance(point, trough - 2.5, trough)
            return left - flank_distance(point, trough, trough + 2.5)

        tie = brentq(imbalance, trough - 1.0, trough + 1.0, xtol=1e-13)
        points.append([tie + shift, height])
        nearer_flank.append(np.sign(shift))  # moving right brings the right flank nearer
    result = check_against_brute_force(path, curve, -10.0, 20.0, np.array(points))
    assert_array_equal(np.sign(result.closest[:, 0] - trough), nearer_flank)


def figure_eight_curve(size: float):
    def curve(u):
        sine, cosine = np.sin(u), np.cos(u)
        return size * sine, size * sine * cosine, size * cosine, size * (cosine**2 - sine**2)

    return curve


@pytest.mark.parametrize("size", [5.0, 1.5])
def test_figure_eight_closest_points_match_brute_force(size: float, generator) -> None:
    path = FigureEightPath(size=size)
    points = generator.uniform(-1.5 * size, 1.5 * size, size=(150, 2))
    points[:3] = [[0.0, 0.0], [0.0, 0.3 * size], [size, 0.0]]
    check_against_brute_force(path, figure_eight_curve(size), 0.0, 2 * math.pi, points)


def test_figure_eight_geometry_and_arc_length(generator) -> None:
    size = 5.0
    path = FigureEightPath(size=size)
    u = generator.uniform(0.0, 2 * math.pi, 60)
    u = u[(np.abs(wrap_angle(u)) > 0.5) & (np.abs(wrap_angle(u - math.pi)) > 0.5)]
    dx, dy = size * np.cos(u), size * np.cos(2 * u)
    ddx, ddy = -size * np.sin(u), -2 * size * np.sin(2 * u)
    speed = np.hypot(dx, dy)
    offsets = generator.uniform(-0.3, 0.3, u.size)
    on_curve = np.stack(figure_eight_curve(size)(u)[:2], axis=1)
    points = on_curve + offsets[:, None] * np.stack([-dy, dx], axis=1) / speed[:, None]
    result = path.query(points)
    assert_allclose(result.closest, on_curve, atol=1e-9)
    assert_allclose(result.lateral, offsets, atol=1e-9)
    assert angle_difference(result.heading, np.arctan2(dy, dx)).max() < 1e-9
    assert_allclose(result.curvature, (dx * ddy - dy * ddx) / speed**3, atol=1e-9)

    def integrand(v):
        return math.hypot(size * math.cos(v), size * math.cos(2 * v))

    expected = [quad(integrand, 0.0, ui, limit=400, epsabs=1e-13)[0] for ui in u]
    assert_allclose(result.arc_length, expected, rtol=0, atol=1e-9)
    assert path.length == pytest.approx(quad(integrand, 0.0, 2 * math.pi, limit=400)[0], 1e-12)


def spline_reference(path: RandomSplinePath) -> CubicSpline:
    return CubicSpline(path.knots, path.waypoints, bc_type=((1, [1.0, 0.0]), (2, [0.0, 0.0])))


@pytest.mark.parametrize("seed", [0, 5])
def test_random_spline_is_the_clamped_natural_cubic_spline(seed: int, generator) -> None:
    path = RandomSplinePath(seed=seed)
    reference = spline_reference(path)
    u = np.concatenate([path.knots, generator.uniform(0.0, path.knots[-1], 200)])
    position, first, second = path.curve(u)
    assert_allclose(position, reference(u), atol=1e-10)
    assert_allclose(first, reference(u, 1), atol=1e-10)
    assert_allclose(second, reference(u, 2), atol=1e-9)
    assert_allclose(position[: path.knots.size], path.waypoints, atol=1e-12)
    # Starts at the origin heading 0; consecutive legs turn at most max_turn.
    start = path.reference(0.0)
    assert (start.x, start.y, start.heading) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    legs = np.diff(path.waypoints, axis=0)
    leg_headings = np.concatenate([[0.0], np.arctan2(legs[:, 1], legs[:, 0])])
    assert np.all(angle_difference(leg_headings[1:], leg_headings[:-1]) <= 0.6 + 1e-12)


@pytest.mark.parametrize(
    "kwargs", [{"seed": 0}, {"seed": 11, "max_turn": 1.5, "spacing": 2.0, "num_waypoints": 10}]
)
def test_random_spline_closest_points_match_brute_force(kwargs: dict, generator) -> None:
    path = RandomSplinePath(**kwargs)
    reference = spline_reference(path)

    def curve(u):
        values, velocity = reference(u), reference(u, 1)
        return values[..., 0], values[..., 1], velocity[..., 0], velocity[..., 1]

    on_curve = path.reference(generator.uniform(0.0, path.length, 150))  # speed 1: t = s
    points = np.stack([on_curve.x, on_curve.y], axis=1)
    points += generator.uniform(-2.0, 2.0, size=(150, 2))
    # Keep points whose closest point is on the spline itself, not on an end ray.
    result = path.query(points)
    on_spline = (result.arc_length > 1e-6) & (result.arc_length < path.length - 1e-6)
    check_against_brute_force(path, curve, 0.0, path.knots[-1], points[on_spline])
    # Arc length against quadrature of |r'(u)| up to the brute-force parameter.
    for point in points[on_spline][:25]:
        u, _, _ = brute_force_closest(curve, 0.0, path.knots[-1], point)
        expected = quad(
            lambda v: float(np.hypot(*reference(v, 1))),
            0.0,
            u,
            points=[k for k in path.knots if 0 < k < u] or None,
            limit=400,
            epsabs=1e-13,
        )[0]
        assert path.query(point).arc_length == pytest.approx(expected, abs=2e-7)


def test_random_spline_continues_along_end_rays() -> None:
    path = RandomSplinePath(seed=0)
    behind = path.query(np.array([[-3.0, 0.5], [-1.0, -0.25]]))
    assert_allclose(behind.closest, [[-3.0, 0.0], [-1.0, 0.0]], atol=1e-12)
    assert_allclose(behind.arc_length, [-3.0, -1.0], atol=1e-12)
    assert_allclose(behind.lateral, [0.5, -0.25], atol=1e-12)
    assert_allclose(behind.heading, 0.0, atol=1e-12)
    assert_array_equal(behind.curvature, 0.0)
    end, first, _ = path.curve(path.knots[-1:])
    tangent = first[0] / np.linalg.norm(first[0])
    beyond = end[0] + 4.0 * tangent + 0.7 * np.array([-tangent[1], tangent[0]])
    result = path.query(beyond)
    assert result.arc_length == pytest.approx(path.length + 4.0, abs=1e-9)
    assert result.lateral == pytest.approx(0.7, abs=1e-9)
    reference = path.reference(np.array([path.length + 4.0]))
    assert_allclose([reference.x[0], reference.y[0]], end[0] + 4.0 * tangent, atol=1e-9)


def test_random_spline_is_reproducible_and_seed_dependent() -> None:
    first, again, other = RandomSplinePath(seed=3), RandomSplinePath(seed=3), RandomSplinePath(4)
    assert_array_equal(first.waypoints, again.waypoints)
    assert_array_equal(first.sample(100), again.sample(100))
    assert first == again and first != other
    assert np.abs(first.waypoints - other.waypoints).max() > 0.1
    assert len(first.waypoints) == 8


# --- time-parametrised references ---------------------------------------------------------------
REFERENCE_TIMES = {
    "l_shape": np.array([0.5, 1.0, 3.0, 5.0, 7.5]),  # avoiding the corner at t = 4 s
    "sinusoid": np.linspace(0.0, 90.0, 13),
    "straight": np.linspace(-5.0, 20.0, 6),
    "circle": np.linspace(0.0, 60.0, 9),
    "figure_eight": np.linspace(0.0, 65.0, 17),
    "random_spline": np.linspace(-2.9, 45.1, 17),  # avoiding s = 0 (curvature jumps there)
}


@pytest.mark.parametrize("name", NAMES)
def test_reference_rates_match_finite_differences(name: str) -> None:
    path = make(name)
    times = REFERENCE_TIMES[name]
    step = 1e-5
    result = path.reference(times)
    assert isinstance(result, Reference) and result.x.shape == times.shape
    ahead, behind = path.reference(times + step), path.reference(times - step)
    velocity_x = (ahead.x - behind.x) / (2 * step)
    velocity_y = (ahead.y - behind.y) / (2 * step)
    assert_allclose(result.speed, np.hypot(velocity_x, velocity_y), rtol=1e-6)
    assert angle_difference(result.heading, np.arctan2(velocity_y, velocity_x)).max() < 1e-6
    turn_rate = wrap_angle(ahead.heading - behind.heading) / (2 * step)
    assert_allclose(result.turn_rate, turn_rate, atol=1e-5)
    assert np.all((result.heading > -math.pi) & (result.heading <= math.pi))


@pytest.mark.parametrize("name", ["l_shape", "straight", "circle", "figure_eight", "random_spline"])
def test_reference_moves_along_the_path_at_reference_speed(name: str) -> None:
    path = make(name)
    times = REFERENCE_TIMES[name]
    result = path.reference(times)
    speed = path.to_dict()["reference_speed"]
    assert_allclose(result.speed, speed)
    on_path = path.query(np.stack([result.x, result.y], axis=-1))
    assert_allclose(on_path.lateral, 0.0, atol=1e-9)
    expected = speed * times
    if path.closed:
        expected = np.mod(expected, path.length)
    assert_allclose(on_path.arc_length, expected, atol=1e-8)
    assert_allclose(result.turn_rate, speed * on_path.curvature, atol=1e-8)


def test_sinusoid_reference_is_paper_a() -> None:
    path = SinusoidPath()
    times = np.array([0.0, 10.0, 33.3])
    result = path.reference(times)
    x = 3.0 + 0.5 * times
    slope = 0.5 * np.cos(0.5 * x) + 0.5
    assert_allclose(result.x, x)
    assert_allclose(result.y, np.sin(0.5 * x) + 0.5 * x + 1.0)
    assert_allclose(result.heading, np.arctan(slope))
    assert_allclose(result.speed, 0.5 * np.hypot(1.0, slope))
    assert_allclose(result.turn_rate, 0.5 * (-0.25 * np.sin(0.5 * x)) / (1 + slope**2))
    # Paper A's leader starts at (3, 2), below the curve (f(3) = 3.497): right of the path.
    assert path.query(np.array([3.0, 2.0])).lateral == pytest.approx(-1.2718510, abs=1e-6)
