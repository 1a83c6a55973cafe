"""Tests of formation_env.geometry (docs/geometry.md)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.spatial import procrustes as scipy_procrustes

from formation_env.geometry import (
    desired_formation,
    formation_l_psi_gamma,
    full_procrustes_distance,
    helmert_submatrix,
    l_psi_gamma,
    look_ahead_points,
    lpsi_drift,
    lpsi_input_matrix,
    lpsi_input_matrix_inverse,
    lpsi_rates,
    procrustes_distance,
    validate_parents,
    wrap_angle,
)

PI = np.pi


def rotation(angle: float) -> np.ndarray:
    """Row-vector rotation: X @ rotation(a) turns every landmark of X by +a."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, s], [-s, c]])


# --------------------------------------------------------------------------- angles, l-ψ-γ


def test_wrap_angle_interval_is_half_open_at_minus_pi():
    assert wrap_angle(-PI) == PI
    assert wrap_angle(PI) == PI
    assert wrap_angle(np.nextafter(-PI, 0.0)) == np.nextafter(-PI, 0.0)
    # just above π: mod(π − a, 2π) rounds up to 2π, and the result must still land in (−π, π]
    just_above = wrap_angle(np.nextafter(PI, 4.0))
    assert -PI < just_above <= PI and abs(np.cos(just_above) + 1.0) < 1e-15
    np.testing.assert_allclose(
        wrap_angle([3 * PI, -3 * PI, 2 * PI, 7.0, -7.0]),
        [PI, PI, 0.0, 7.0 - 2 * PI, -7.0 + 2 * PI],
        atol=1e-12,
    )
    # in-range values are untouched, bit for bit (no precision loss for tiny angles)
    assert wrap_angle(1e-20) == 1e-20
    values = np.random.default_rng(1).uniform(-50, 50, size=(4, 1000))
    wrapped = wrap_angle(values)
    assert wrapped.shape == values.shape
    assert np.all((wrapped > -PI) & (wrapped <= PI))
    np.testing.assert_allclose(np.cos(wrapped), np.cos(values), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(values), atol=1e-12)


def test_look_ahead_points_offset_along_heading():
    points = look_ahead_points([0.0, 1.0], [0.0, 2.0], [0.0, PI / 2], 0.3)
    np.testing.assert_allclose(points, [[0.3, 0.0], [1.0, 2.3]], atol=1e-15)
    per_robot = look_ahead_points(
        np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), [0.1, 0.2, 0.3]
    )
    assert per_robot.shape == (2, 3, 2)
    np.testing.assert_allclose(per_robot[1, :, 0], [0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    "follower, follower_heading, leader_heading, expected",
    [
        # straight behind a leader heading +x, same heading: ψ = π (not −π), γ = π
        ((-2.0, 0.0), 0.0, 0.0, (2.0, PI, PI)),
        # left of the leader, follower facing the leader's heading: ψ = +π/2, γ = π/2
        ((0.0, 3.0), 0.0, 0.0, (3.0, PI / 2, PI / 2)),
        # right of the leader
        ((0.0, -3.0), 0.0, 0.0, (3.0, -PI / 2, -PI / 2)),
        # ahead of the leader, follower facing back at it: γ = 0 − π → π
        ((4.0, 0.0), PI, 0.0, (4.0, 0.0, PI)),
        # leader heading north, follower to the west = on its left
        ((-1.0, 0.0), PI / 2, PI / 2, (1.0, PI / 2, PI / 2)),
        # leader heading north, follower to the south = behind: −π/2 − π/2 wraps to +π
        ((0.0, -1.0), PI / 2, PI / 2, (1.0, PI, PI)),
        # behind-left at 45°: ψ = 3π/4, γ = 3π/4 − θ_F
        ((-1.0, 1.0), 0.25, 0.0, (np.sqrt(2.0), 3 * PI / 4, 3 * PI / 4 - 0.25)),
    ],
)
def test_l_psi_gamma_hand_cases(follower, follower_heading, leader_heading, expected):
    leader = np.array([0.0, 0.0])
    l, psi, gamma = l_psi_gamma(np.array(follower), follower_heading, leader, leader_heading)
    np.testing.assert_allclose((l, psi, gamma), expected, atol=1e-14)
    # translation of both points leaves the result unchanged
    shift = np.array([12.5, -7.0])
    moved = l_psi_gamma(
        np.array(follower) + shift, follower_heading, leader + shift, leader_heading
    )
    np.testing.assert_allclose(moved, expected, atol=1e-12)


def test_formation_l_psi_gamma_uses_each_direct_leader():
    # chain 0 ← 1 ← 2 and 3 on robot 0
    points = np.array([[0.0, 0.0], [-1.0, 0.0], [-1.0, -2.0], [0.0, 5.0]])
    headings = np.array([0.0, PI / 2, 0.0, -PI / 2])
    l, psi, gamma = formation_l_psi_gamma(points, headings, [-1, 0, 1, 0])
    np.testing.assert_allclose(l, [1.0, 2.0, 5.0])
    # robot 2 is south of robot 1, which heads north: behind it, ψ = π
    np.testing.assert_allclose(psi, [PI, PI, PI / 2])
    np.testing.assert_allclose(gamma, wrap_angle(headings[[0, 1, 0]] + psi - headings[1:]))
    batch = formation_l_psi_gamma(
        np.broadcast_to(points, (3, 2, 4, 2)), np.broadcast_to(headings, (3, 2, 4)), [-1, 0, 1, 0]
    )
    assert all(item.shape == (3, 2, 3) for item in batch)
    np.testing.assert_allclose(batch[0][2, 1], l)


@pytest.mark.parametrize(
    "parents",
    [
        [0, 0, 1],
        [-1, 0],
        [-1, 0, 3],
        [-1, 2, 1],
        [-1, 1, 0],
        [-1, 0.0, 1.0],
        [[-1, 0, 1]],
        [-1, -1, 0],
    ],
)
def test_bad_trees_raise(parents):
    points = np.zeros((3, 2))
    with pytest.raises(ValueError):
        formation_l_psi_gamma(points, np.zeros(3), parents)
    with pytest.raises(ValueError):
        desired_formation(np.zeros(2), np.zeros(3), parents, np.ones(2), np.zeros(2))


def test_validate_parents_accepts_any_order_tree():
    np.testing.assert_array_equal(validate_parents((-1, 2, 0, 1), 4), [-1, 2, 0, 1])


# --------------------------------------------------------------------------- l-ψ rates


def unicycle_step(x, y, theta, speed, turn_rate, dt):
    """Exact unicycle motion of the axle centre P0 over dt at constant (v, ω), ω ≠ 0."""
    theta_new = theta + turn_rate * dt
    radius = speed / turn_rate
    return (
        x + radius * (np.sin(theta_new) - np.sin(theta)),
        y - radius * (np.cos(theta_new) - np.cos(theta)),
        theta_new,
    )


def l_psi_after(state_f, state_l, inputs_f, inputs_l, offset_f, offset_l, dt):
    xf, yf, tf = unicycle_step(*state_f, *inputs_f, dt)
    xl, yl, tl = unicycle_step(*state_l, *inputs_l, dt)
    l, psi, _ = l_psi_gamma(
        look_ahead_points(xf, yf, tf, offset_f), tf, look_ahead_points(xl, yl, tl, offset_l), tl
    )
    return l, psi


@pytest.fixture(scope="module")
def random_pairs():
    rng = np.random.default_rng(20240607)
    n = 200
    leader = (rng.uniform(-10, 10, n), rng.uniform(-10, 10, n), rng.uniform(-PI, PI, n))
    distance = rng.uniform(1.0, 6.0, n)
    direction = rng.uniform(-PI, PI, n)
    follower = (
        leader[0] + distance * np.cos(direction),
        leader[1] + distance * np.sin(direction),
        rng.uniform(-PI, PI, n),
    )
    sign = rng.choice([-1.0, 1.0], size=(2, n))
    inputs_f = (rng.uniform(-2, 2, n), sign[0] * rng.uniform(0.5, 2.0, n))
    inputs_l = (rng.uniform(-2, 2, n), sign[1] * rng.uniform(0.5, 2.0, n))
    return follower, leader, inputs_f, inputs_l


def test_lpsi_rates_match_finite_difference(random_pairs):
    follower, leader, inputs_f, inputs_l = random_pairs
    offset_f, offset_l = 0.3, 0.35  # distinct so that swapping L_F and L_L would be caught
    h = 1e-5
    l_plus, psi_plus = l_psi_after(follower, leader, inputs_f, inputs_l, offset_f, offset_l, h)
    l_minus, psi_minus = l_psi_after(follower, leader, inputs_f, inputs_l, offset_f, offset_l, -h)
    l_dot_fd = (l_plus - l_minus) / (2 * h)
    psi_dot_fd = wrap_angle(psi_plus - psi_minus) / (2 * h)

    l, psi, gamma = l_psi_gamma(
        look_ahead_points(*follower, offset_f),
        follower[2],
        look_ahead_points(*leader, offset_l),
        leader[2],
    )
    l_dot, psi_dot = lpsi_rates(l, psi, gamma, *inputs_f, *inputs_l, offset_f, offset_l)
    scale = np.hypot(l_dot_fd, l * psi_dot_fd) + 1.0
    np.testing.assert_array_less(np.abs(l_dot - l_dot_fd) / scale, 1e-6)
    np.testing.assert_array_less(np.abs(l * (psi_dot - psi_dot_fd)) / scale, 1e-6)

    # Dropping the leader's look-ahead terms (Desai's L_L = 0 rates applied to look-ahead points)
    # is wrong by exactly L_L·|ω_L| in (l̇, l·ψ̇): far above the finite-difference error.
    l_dot_wrong, psi_dot_wrong = lpsi_rates(l, psi, gamma, *inputs_f, *inputs_l, offset_f, 0.0)
    error = np.hypot(l_dot_wrong - l_dot_fd, l * (psi_dot_wrong - psi_dot_fd))
    np.testing.assert_allclose(error, offset_l * np.abs(inputs_l[1]), rtol=1e-5)
    assert error.min() > 0.1


def test_rates_are_input_matrix_times_input_plus_drift(random_pairs):
    follower, leader, inputs_f, inputs_l = random_pairs
    l, psi, gamma = l_psi_gamma(
        look_ahead_points(*follower, 0.3), follower[2], look_ahead_points(*leader, 0.4), leader[2]
    )
    G = lpsi_input_matrix(l, gamma, 0.3)
    F = lpsi_drift(l, psi, *inputs_l, 0.4)
    u = np.stack(inputs_f, axis=-1)
    expected = np.einsum("...ij,...j->...i", G, u) + F
    l_dot, psi_dot = lpsi_rates(l, psi, gamma, *inputs_f, *inputs_l, 0.3, 0.4)
    np.testing.assert_allclose(
        np.stack((l_dot, psi_dot), axis=-1), expected, rtol=1e-13, atol=1e-13
    )
    assert G.shape == (200, 2, 2) and F.shape == (200, 2)
    np.testing.assert_allclose(np.linalg.det(G), 0.3 / l, rtol=1e-12)


def test_input_matrix_inverse():
    rng = np.random.default_rng(3)
    l = rng.uniform(0.5, 8.0, (4, 6))
    gamma = rng.uniform(-PI, PI, (4, 6))
    offset = rng.uniform(0.1, 0.5, 6)
    G = lpsi_input_matrix(l, gamma, offset)
    G_inv = lpsi_input_matrix_inverse(l, gamma, offset)
    assert G.shape == G_inv.shape == (4, 6, 2, 2)
    np.testing.assert_allclose(G @ G_inv, np.broadcast_to(np.eye(2), G.shape), atol=1e-12)
    np.testing.assert_allclose(G_inv @ G, np.broadcast_to(np.eye(2), G.shape), atol=1e-12)
    np.testing.assert_allclose(G_inv, np.linalg.inv(G), rtol=1e-10, atol=1e-12)


# --------------------------------------------------------------------------- desired formation


def random_formation(rng, parents, batch=()):
    robots = len(parents)
    headings = rng.uniform(-PI, PI, batch + (robots,))
    points = rng.uniform(-10, 10, batch + (robots, 2))
    return points, headings


@pytest.mark.parametrize("parents", [[-1, 0, 0], [-1, 0, 1, 2], [-1, 0, 0, 1, 1, 3], [-1, 2, 0, 1]])
def test_desired_formation_from_actual_l_psi_reproduces_points(parents):
    rng = np.random.default_rng(len(parents))
    points, headings = random_formation(rng, parents, batch=(3, 5))
    l, psi, _ = formation_l_psi_gamma(points, headings, parents)
    desired = desired_formation(points[..., 0, :], headings, parents, l, psi)
    assert desired.shape == points.shape
    np.testing.assert_allclose(desired, points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(procrustes_distance(points, desired), 0.0, atol=1e-12)
    np.testing.assert_allclose(full_procrustes_distance(points, desired), 0.0, atol=1e-12)


def test_chain_needs_the_actual_headings():
    # A 4-robot chain with distinct headings: the leader-rigid construction differs.
    parents = [-1, 0, 1, 2]
    points = np.array([[0.0, 0.0], [-3.0, 1.0], [-5.0, 4.0], [-4.0, 8.0]])
    headings = np.array([0.0, 0.7, -1.1, 2.5])
    l, psi, _ = formation_l_psi_gamma(points, headings, parents)
    exact = desired_formation(points[0], headings, parents, l, psi)
    assert procrustes_distance(points, exact) < 1e-12
    rigid = desired_formation(points[0], np.full(4, headings[0]), parents, l, psi)
    assert procrustes_distance(points, rigid) > 1.0


def test_paper_b_v_formation():
    leader = np.array([2.0, -1.0])
    desired = desired_formation(
        leader, np.zeros(3), [-1, 0, 0], [5.0, 5.0], [3 * PI / 4, -3 * PI / 4]
    )
    half = 5.0 / np.sqrt(2.0)
    np.testing.assert_allclose(
        desired, [leader, leader + [-half, half], leader + [-half, -half]], atol=1e-12
    )
    # behind the leader (x smaller), follower 1 on its left (+y), follower 2 on its right
    assert desired[1, 0] < leader[0] and desired[1, 1] > leader[1]
    assert desired[2, 0] < leader[0] and desired[2, 1] < leader[1]
    # a leader heading north keeps the V behind it (south) with robot 1 on the west (left)
    turned = desired_formation(
        leader, np.full(3, PI / 2), [-1, 0, 0], [5.0, 5.0], [3 * PI / 4, -3 * PI / 4]
    )
    np.testing.assert_allclose(turned[1], leader + [-half, -half], atol=1e-12)
    np.testing.assert_allclose(turned[2], leader + [half, -half], atol=1e-12)


def test_desired_formation_batched_targets():
    rng = np.random.default_rng(9)
    parents = [-1, 0, 1]
    points, headings = random_formation(rng, parents, batch=(4,))
    distance = rng.uniform(1, 5, (4, 2))
    bearing = rng.uniform(-PI, PI, (4, 2))
    batched = desired_formation(points[:, 0], headings, parents, distance, bearing)
    for b in range(4):
        one = desired_formation(points[b, 0], headings[b], parents, distance[b], bearing[b])
        np.testing.assert_allclose(batched[b], one, atol=1e-14)
    with pytest.raises(ValueError):
        desired_formation(points[:, 0], headings, parents, distance[:, :1], bearing)


# --------------------------------------------------------------------------- Procrustes


def test_helmert_submatrix():
    H = helmert_submatrix(3)
    np.testing.assert_allclose(
        H,
        [
            [-1 / np.sqrt(2), 1 / np.sqrt(2), 0.0],
            [-1 / np.sqrt(6), -1 / np.sqrt(6), 2 / np.sqrt(6)],
        ],
    )
    for k in (1, 2, 5, 9):
        H = helmert_submatrix(k)
        assert H.shape == (k - 1, k)
        np.testing.assert_allclose(H @ H.T, np.eye(k - 1), atol=1e-14)
        np.testing.assert_allclose(H @ np.ones(k), 0.0, atol=1e-14)
        np.testing.assert_allclose(H.T @ H, np.eye(k) - 1.0 / k, atol=1e-14)
    for bad in (0, -2, 2.5, True):
        with pytest.raises(ValueError):
            helmert_submatrix(bad)


def brute_force_distance(X: np.ndarray, Y: np.ndarray) -> float:
    """min over a rotation angle of ‖H X − H Y Γ(α)‖_F: dense grid, then a bounded refinement."""
    H = helmert_submatrix(X.shape[0])
    HX, HY = H @ X, H @ Y

    def objective(angle: float) -> float:
        return float(np.linalg.norm(HX - HY @ rotation(angle)))

    grid = np.linspace(-PI, PI, 7201)
    best = grid[np.argmin([objective(a) for a in grid])]
    step = grid[1] - grid[0]
    result = minimize_scalar(
        objective, bounds=(best - step, best + step), method="bounded", options={"xatol": 1e-13}
    )
    return min(result.fun, objective(best))


def svd_distance(X: np.ndarray, Y: np.ndarray) -> float:
    """Determinant-corrected SVD solution of the orthogonal Procrustes problem in SO(2)."""
    H = helmert_submatrix(X.shape[0])
    HX, HY = H @ X, H @ Y
    U, _, Vt = np.linalg.svd(HY.T @ HX)
    D = np.diag([1.0, np.sign(np.linalg.det(U @ Vt))])
    return float(np.linalg.norm(HX - HY @ (U @ D @ Vt)))


@pytest.fixture(scope="module")
def configurations():
    rng = np.random.default_rng(42)
    return [
        (rng.normal(scale=3.0, size=(k, 2)), rng.normal(scale=3.0, size=(k, 2)))
        for k in (2, 3, 3, 4, 5, 7, 10)
        for _ in range(3)
    ]


def test_procrustes_matches_brute_force_and_svd(configurations):
    for X, Y in configurations:
        d = procrustes_distance(X, Y)
        assert abs(d - brute_force_distance(X, Y)) < 1e-9
        assert abs(d - svd_distance(X, Y)) < 1e-9
        # the subtraction closed form the docs state
        x = (X - X.mean(0)) @ [1, 1j]
        y = (Y - Y.mean(0)) @ [1, 1j]
        closed = np.sqrt(max(0.0, np.vdot(x, x).real + np.vdot(y, y).real - 2 * abs(np.vdot(y, x))))
        assert abs(d - closed) < 1e-9


def test_procrustes_is_not_reflection_invariant():
    X = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 1.0]])
    mirrored = X * [1.0, -1.0]
    assert procrustes_distance(X, mirrored) > 0.5
    assert abs(procrustes_distance(X, mirrored) - svd_distance(X, mirrored)) < 1e-12


def test_procrustes_zero_symmetric_and_invariant(configurations):
    rng = np.random.default_rng(7)
    for X, Y in configurations:
        assert procrustes_distance(X, X) == 0.0
        d = procrustes_distance(X, Y)
        assert d > 1e-3
        assert abs(d - procrustes_distance(Y, X)) < 1e-12
        moved_X = X @ rotation(rng.uniform(-PI, PI)) + rng.normal(scale=50.0, size=2)
        moved_Y = Y @ rotation(rng.uniform(-PI, PI)) + rng.normal(scale=50.0, size=2)
        assert abs(procrustes_distance(moved_X, Y) - d) < 1e-10
        assert abs(procrustes_distance(X, moved_Y) - d) < 1e-10
        assert abs(procrustes_distance(moved_X, moved_Y) - d) < 1e-10
        assert procrustes_distance(X, moved_X) < 1e-10
        # it is a size-and-shape distance: scaling changes it
        assert abs(procrustes_distance(X, 2.0 * X) - np.linalg.norm(X - X.mean(0))) < 1e-10


def test_procrustes_small_distance_keeps_precision():
    # the subtraction form is only good to ~1e-7 m here; the residual form keeps a 1e-9 m offset
    X = np.array([[0.0, 0.0], [-3.5, 3.5], [-3.5, -3.5]]) + 100.0
    move = np.array([[0.0, 0.0], [1e-9, 0.0], [0.0, 0.0]])
    # first order: the centred move minus its component along the infinitesimal rotation i·x
    centred_move = move - move.mean(0)
    tangent = (X - X.mean(0)) @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    tangent /= np.linalg.norm(tangent)
    expected = np.linalg.norm(centred_move - np.sum(centred_move * tangent) * tangent)
    assert expected > 5e-10
    assert abs(procrustes_distance(X, X + move) - expected) < 1e-13
    assert abs(procrustes_distance(X + move, X) - expected) < 1e-13


def test_full_procrustes_matches_scipy(configurations):
    for X, Y in configurations:
        if X.shape[0] < 3:
            continue
        _, _, disparity = scipy_procrustes(X, Y)
        d_full = full_procrustes_distance(X, Y)
        # scipy also allows reflections: its disparity is the smaller of the two sin²ρ
        d_mirror = full_procrustes_distance(X, Y * [1.0, -1.0])
        assert abs(disparity - min(d_full, d_mirror) ** 2) < 1e-12
        xc, yc = X - X.mean(0), Y - Y.mean(0)
        if np.linalg.det(yc.T @ xc) >= 0:
            assert abs(disparity - d_full**2) < 1e-12
        # cos ρ = |⟨x, y⟩| / (‖x‖‖y‖)
        x, y = xc @ [1, 1j], yc @ [1, 1j]
        cos_rho = abs(np.vdot(x, y)) / (np.linalg.norm(x) * np.linalg.norm(y))
        assert abs(d_full - np.sqrt(1 - cos_rho**2)) < 1e-12


def test_full_procrustes_scale_invariant_bounded(configurations):
    rng = np.random.default_rng(11)
    for X, Y in configurations:
        d = full_procrustes_distance(X, Y)
        assert 0.0 <= d <= 1.0
        for scale in (1e-3, 0.5, 7.0, 1e3):
            moved = scale * Y @ rotation(rng.uniform(-PI, PI)) + rng.normal(size=2)
            assert abs(full_procrustes_distance(X, moved) - d) < 1e-12
            assert full_procrustes_distance(Y, moved) < 1e-12
        assert abs(full_procrustes_distance(Y, X) - d) < 1e-12
        assert full_procrustes_distance(X, X) < 1e-15


def test_batched_equals_per_item():
    rng = np.random.default_rng(5)
    k = 4
    X = rng.normal(size=(5, 7, k, 2))
    Y = rng.normal(size=(5, 7, k, 2))
    distance = procrustes_distance(X, Y)
    full = full_procrustes_distance(X, Y)
    assert distance.shape == full.shape == (5, 7)
    for i in range(5):
        for j in range(7):
            assert abs(distance[i, j] - procrustes_distance(X[i, j], Y[i, j])) < 1e-14
            assert abs(distance[i, j] - svd_distance(X[i, j], Y[i, j])) < 1e-9
            assert abs(full[i, j] - full_procrustes_distance(X[i, j], Y[i, j])) < 1e-14
    broadcast = procrustes_distance(X, Y[0, 0])
    assert broadcast.shape == (5, 7)
    assert abs(broadcast[3, 2] - procrustes_distance(X[3, 2], Y[0, 0])) < 1e-14
    with pytest.raises(ValueError):
        procrustes_distance(X, Y[..., :3, :])
    with pytest.raises(ValueError):
        full_procrustes_distance(X[..., :1], Y[..., :1])


def test_degenerate_configurations_are_finite():
    point = np.full((3, 2), 0.1)  # centring these does not give exact zeros
    other = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    for X, Y in ((point, other), (other, point), (point, point * 7.0), (point, point)):
        assert np.isfinite(procrustes_distance(X, Y))
        assert np.isfinite(full_procrustes_distance(X, Y))
    np.testing.assert_allclose(
        procrustes_distance(point, other), np.linalg.norm(other - other.mean(0))
    )
    assert full_procrustes_distance(point, other) == 1.0
    assert full_procrustes_distance(other, point) == 1.0
    assert full_procrustes_distance(point, 7.0 * point) == 0.0
    assert procrustes_distance(np.zeros((3, 2)), np.zeros((3, 2))) == 0.0
    # a single landmark: no shape, no size
    assert procrustes_distance(np.ones((1, 2)), np.zeros((1, 2))) == 0.0
    assert full_procrustes_distance(np.ones((1, 2)), np.zeros((1, 2))) == 0.0
