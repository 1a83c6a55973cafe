"""Formation geometry (docs/geometry.md): look-ahead points, l-ψ-γ, their rates, the desired
formation and the Procrustes distances.

Every function is vectorised over arbitrary leading dimensions ``...`` and follows numpy
broadcasting. Units are SI (m, rad, m/s, rad/s); angles are returned wrapped to (−π, π].
Derivations and conventions: ``docs/geometry.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

_TWO_PI = 2.0 * np.pi
# A configuration whose centred size is below this many ulps of its coordinates is "all points
# coincident": centring k equal floats does not always give exact zeros (0.1 + 0.1 + 0.1 ≠ 0.3).
_DEGENERATE_ULPS = 64.0


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles (rad) to (−π, π]; values already in range are returned unchanged (bit-exact)."""
    angle = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - angle, _TWO_PI)
    wrapped = np.where(wrapped <= -np.pi, wrapped + _TWO_PI, wrapped)  # mod may round up to 2π
    return np.where((angle > -np.pi) & (angle <= np.pi), angle, wrapped)


def look_ahead_points(
    x: ArrayLike, y: ArrayLike, heading: ArrayLike, offset: ArrayLike
) -> FloatArray:
    """Points ``offset`` ahead of (x, y) along ``heading``: (x, y) + offset·(cos, sin).

    Args:
        x, y: reference point (m), e.g. the axle centre P0 or the centre of mass Pc, shape (...).
        heading: θ (rad), shape (...).
        offset: look-ahead distance from that reference point (m), scalar or broadcastable.
            For the dynamic plants (L measured from Pc) pass Pc with L, or P0 with L + d.

    Returns:
        Look-ahead points, shape (..., 2) (m).
    """
    x, y, heading, offset = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (x, y, heading, offset))
    )
    return np.stack((x + offset * np.cos(heading), y + offset * np.sin(heading)), axis=-1)


def l_psi_gamma(
    follower_point: ArrayLike,
    follower_heading: ArrayLike,
    leader_point: ArrayLike,
    leader_heading: ArrayLike,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Separation l, bearing ψ and relative heading γ of a follower from its direct leader.

    l = |P_F − P_L|, ψ = wrap(atan2(P_F,y − P_L,y, P_F,x − P_L,x) − θ_L) (the follower's bearing
    seen from the leader, in the leader's frame: 0 ahead, +π/2 to the left),
    γ = wrap(θ_L + ψ − θ_F).

    Args:
        follower_point, leader_point: look-ahead points P_F, P_L (m), shape (..., 2).
        follower_heading, leader_heading: θ_F, θ_L (rad), shape (...).

    Returns:
        (l, ψ, γ), each shape (...), in (m, rad, rad). For coincident points (l = 0) the
        bearing is atan2(0, 0) = 0, so ψ = wrap(−θ_L).
    """
    delta = np.asarray(follower_point, dtype=float) - np.asarray(leader_point, dtype=float)
    leader_heading = np.asarray(leader_heading, dtype=float)
    separation = np.hypot(delta[..., 0], delta[..., 1])
    bearing = wrap_angle(np.arctan2(delta[..., 1], delta[..., 0]) - leader_heading)
    relative_heading = wrap_angle(leader_heading + bearing - np.asarray(follower_heading, float))
    return separation, bearing, relative_heading


def validate_parents(parents: Sequence[int] | ArrayLike, robot_count: int) -> NDArray[np.intp]:
    """Check a formation tree and return it as an integer array of length ``robot_count``.

    ``parents[0] == -1`` (robot 0 is the leader); for j ≥ 1, ``parents[j]`` in [0, R) is robot
    j's direct leader, and following parents from any robot must reach robot 0 (no cycles).
    Raises ``ValueError`` otherwise.
    """
    array = np.asarray(parents)
    if array.ndim != 1 or (array.size and array.dtype.kind not in "iu"):
        raise ValueError(f"parents must be a 1-D sequence of integers, got {parents!r}")
    if array.size != robot_count or robot_count < 1:
        raise ValueError(
            f"parents has length {array.size}; it must equal the robot count {robot_count} (>= 1)"
        )
    return np.array(_ancestor_matrix(tuple(int(p) for p in array))[0], dtype=np.intp)


@lru_cache(maxsize=256)
def _ancestor_matrix(parents: tuple[int, ...]) -> tuple[tuple[int, ...], FloatArray]:
    """Validate ``parents``; return it and A (R, R−1): A[j, i−1] = 1 iff follower i is on the
    path from robot j up to the leader (j itself included), so P_j = P_0 + Σ_i A[j, i−1]·o_i."""
    robot_count = len(parents)
    if parents[0] != -1:
        raise ValueError(f"parents[0] must be -1 (robot 0 is the leader), got {parents[0]}")
    for j, parent in enumerate(parents[1:], start=1):
        if not 0 <= parent < robot_count or parent == j:
            raise ValueError(
                f"parents[{j}] = {parent} must be in [0, {robot_count}) and differ from {j}"
            )
    ancestors = np.zeros((robot_count, robot_count - 1))
    for j in range(1, robot_count):
        node, steps = j, 0
        while node != 0:
            if steps >= robot_count:
                raise ValueError(f"parents {list(parents)} contain a cycle through robot {j}")
            ancestors[j, node - 1] = 1.0
            node, steps = parents[node], steps + 1
    ancestors.setflags(write=False)
    return parents, ancestors


def formation_l_psi_gamma(
    points: ArrayLike, headings: ArrayLike, parents: Sequence[int] | ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """l, ψ, γ of every follower with respect to its direct leader in the tree ``parents``.

    Args:
        points: look-ahead points of all robots (m), shape (..., R, 2); robot 0 is the leader.
        headings: θ of all robots (rad), shape (..., R).
        parents: the formation tree, see :func:`validate_parents`.

    Returns:
        (l, ψ, γ), each shape (..., R − 1); index j − 1 is robot j.
    """
    points = np.asarray(points, dtype=float)
    headings = np.asarray(headings, dtype=float)
    tree = validate_parents(parents, points.shape[-2])
    leaders = tree[1:]
    return l_psi_gamma(
        points[..., 1:, :], headings[..., 1:], points[..., leaders, :], headings[..., leaders]
    )


def lpsi_input_matrix(l: ArrayLike, gamma: ArrayLike, follower_offset: ArrayLike) -> FloatArray:
    """Input matrix G of ż = G u + F, z = (l, ψ), u = (v_F, ω_F) (docs/geometry.md).

    G = [[cos γ, L_F sin γ], [−sin γ / l, L_F cos γ / l]], det G = L_F / l.

    Args:
        l: separation (m, > 0), gamma: relative heading γ (rad),
        follower_offset: L_F, the follower's look-ahead distance from its axle centre P0 (m);
        all broadcastable to (...).

    Returns:
        G, shape (..., 2, 2).
    """
    l, gamma, offset = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (l, gamma, follower_offset))
    )
    cos_gamma, sin_gamma = np.cos(gamma), np.sin(gamma)
    row_l = np.stack((cos_gamma, offset * sin_gamma), axis=-1)
    row_psi = np.stack((-sin_gamma / l, offset * cos_gamma / l), axis=-1)
    return np.stack((row_l, row_psi), axis=-2)


def lpsi_input_matrix_inverse(
    l: ArrayLike, gamma: ArrayLike, follower_offset: ArrayLike
) -> FloatArray:
    """G⁻¹ = [[cos γ, −l sin γ], [sin γ / L_F, l cos γ / L_F]], shape (..., 2, 2); L_F > 0 (m)."""
    l, gamma, offset = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (l, gamma, follower_offset))
    )
    cos_gamma, sin_gamma = np.cos(gamma), np.sin(gamma)
    row_speed = np.stack((cos_gamma, -l * sin_gamma), axis=-1)
    row_turn = np.stack((sin_gamma / offset, l * cos_gamma / offset), axis=-1)
    return np.stack((row_speed, row_turn), axis=-2)


def lpsi_drift(
    l: ArrayLike,
    psi: ArrayLike,
    leader_speed: ArrayLike,
    leader_turn_rate: ArrayLike,
    leader_offset: ArrayLike,
) -> FloatArray:
    """Drift F of ż = G u + F caused by the leader's motion (docs/geometry.md).

    F = (−v_L cos ψ − L_L ω_L sin ψ, (v_L sin ψ − L_L ω_L cos ψ) / l − ω_L).

    Args:
        l: separation (m, > 0), psi: bearing ψ (rad),
        leader_speed: v_L of the leader's axle centre P0 (m/s), leader_turn_rate: ω_L (rad/s),
        leader_offset: L_L, the leader's look-ahead distance from its P0 (m);
        all broadcastable to (...).

    Returns:
        F = (drift of l̇ in m/s, drift of ψ̇ in rad/s), shape (..., 2).
    """
    l, psi, speed, turn_rate, offset = np.broadcast_arrays(
        *(
            np.asarray(a, dtype=float)
            for a in (l, psi, leader_speed, leader_turn_rate, leader_offset)
        )
    )
    cos_psi, sin_psi = np.cos(psi), np.sin(psi)
    l_drift = -speed * cos_psi - offset * turn_rate * sin_psi
    psi_drift = (speed * sin_psi - offset * turn_rate * cos_psi) / l - turn_rate
    return np.stack((l_drift, psi_drift), axis=-1)


def lpsi_rates(
    l: ArrayLike,
    psi: ArrayLike,
    gamma: ArrayLike,
    follower_speed: ArrayLike,
    follower_turn_rate: ArrayLike,
    leader_speed: ArrayLike,
    leader_turn_rate: ArrayLike,
    follower_offset: ArrayLike,
    leader_offset: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """(l̇, ψ̇) = G u + F for unicycle inputs (v, ω) of both robots' axle centres P0.

    l̇ = v_F cos γ + L_F ω_F sin γ − v_L cos ψ − L_L ω_L sin ψ
    ψ̇ = (v_L sin ψ − v_F sin γ + L_F ω_F cos γ − L_L ω_L cos ψ) / l − ω_L

    Args:
        l (m, > 0), psi (rad), gamma (rad): the current l-ψ-γ,
        follower_speed, leader_speed: v_F, v_L (m/s), follower_turn_rate, leader_turn_rate:
        ω_F, ω_L (rad/s), follower_offset, leader_offset: L_F, L_L, each look-ahead distance
        from that robot's own P0 (m); all broadcastable to (...).

    Returns:
        (l̇ in m/s, ψ̇ in rad/s), each shape (...).
    """
    gamma = np.asarray(gamma, dtype=float)
    l = np.asarray(l, dtype=float)
    follower_speed = np.asarray(follower_speed, dtype=float)
    follower_spin = np.asarray(follower_offset, dtype=float) * np.asarray(follower_turn_rate, float)
    drift = lpsi_drift(l, psi, leader_speed, leader_turn_rate, leader_offset)
    cos_gamma, sin_gamma = np.cos(gamma), np.sin(gamma)
    l_dot = follower_speed * cos_gamma + follower_spin * sin_gamma + drift[..., 0]
    psi_dot = (follower_spin * cos_gamma - follower_speed * sin_gamma) / l + drift[..., 1]
    return l_dot, psi_dot


def desired_formation(
    leader_point: ArrayLike,
    headings: ArrayLike,
    parents: Sequence[int] | ArrayLike,
    desired_distance: ArrayLike,
    desired_bearing: ArrayLike,
) -> FloatArray:
    """Desired look-ahead points of all robots, built down the tree from the leader's point.

    Robot 0 sits at ``leader_point``; robot j at P_k + l_d,j·(cos(θ_k + ψ_d,j), sin(θ_k + ψ_d,j)),
    with k = parents[j], P_k the parent's DESIRED point and θ_k = headings[..., k].

    Two uses:
      * actual headings of all robots: the slots are measured in each parent's frame, exactly as
        ψ is, so the result equals the actual points (d_P = 0) whenever every (l, ψ) is at its
        desired value (docs/geometry.md). Use this for the shape-distortion metric.
      * the leader heading broadcast to all robots
        (``np.broadcast_to(theta_L[..., None], (..., R))``): a formation rigidly attached to
        the leader's pose. For a star tree (every parent is 0)
        both uses coincide.

    Args:
        leader_point: the leader's look-ahead point (m), shape (..., 2).
        headings: θ of the robots (rad), shape (..., R).
        parents: the formation tree, see :func:`validate_parents`.
        desired_distance: l_d per follower (m), shape (R − 1,) or (..., R − 1); index j − 1 is
            robot j.
        desired_bearing: ψ_d per follower (rad), same shape rules.

    Returns:
        Desired points, shape (..., R, 2) (m).
    """
    leader_point = np.asarray(leader_point, dtype=float)
    headings = np.asarray(headings, dtype=float)
    robot_count = headings.shape[-1]
    tree = validate_parents(parents, robot_count)
    _, ancestors = _ancestor_matrix(tuple(int(p) for p in tree))
    distance = np.asarray(desired_distance, dtype=float)
    bearing = np.asarray(desired_bearing, dtype=float)
    for name, value in (("desired_distance", distance), ("desired_bearing", bearing)):
        if value.ndim == 0 or value.shape[-1] != robot_count - 1:
            raise ValueError(
                f"{name} must have last dimension R - 1 = {robot_count - 1}, "
                f"got shape {value.shape}"
            )
    slot_angle = headings[..., tree[1:]] + bearing  # (..., R − 1)
    offsets = distance[..., None] * np.stack((np.cos(slot_angle), np.sin(slot_angle)), axis=-1)
    # P_j = P_0 + sum of the offsets of every follower on the path from j up to the leader.
    relative = np.einsum("ji,...ic->...jc", ancestors, offsets)
    return leader_point[..., None, :] + relative


def helmert_submatrix(k: int) -> FloatArray:
    """Helmert sub-matrix H, shape (k − 1, k) (docs/geometry.md).

    Row j (j = 1..k−1) holds h_j = −1/√(j(j+1)) in its first j entries, −j·h_j at column j + 1
    (1-based) and zeros after. Its rows are orthonormal and orthogonal to (1, …, 1), so
    HᵀH = I − 11ᵀ/k and ‖H X‖_F = ‖X − mean X‖_F.
    """
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"k must be an integer >= 1 (the number of landmarks), got {k!r}")
    rows = np.arange(1, k)[:, None]
    columns = np.arange(1, k + 1)[None, :]
    h = -1.0 / np.sqrt(rows * (rows + 1.0))
    return np.where(columns <= rows, h, np.where(columns == rows + 1, -rows * h, 0.0))


def _centred(configuration: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Centred configuration X − mean X, shape (..., k, 2), and the largest magnitude of its raw
    coordinates, shape (...), against which degeneracy is judged."""
    array = np.asarray(configuration, dtype=float)
    if array.ndim < 2 or array.shape[-1] != 2:
        raise ValueError(f"a configuration must have shape (..., k, 2), got {array.shape}")
    centred = array - array.mean(axis=-2, keepdims=True)
    return centred, np.max(np.abs(array), axis=(-2, -1), initial=0.0)


def _check_same_landmarks(x: np.ndarray, y: np.ndarray) -> None:
    if x.shape[-2] != y.shape[-2]:
        raise ValueError(
            f"configurations have {x.shape[-2]} and {y.shape[-2]} landmarks; they must match"
        )


def _complex_inner(y: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Real and imaginary parts of ⟨y, x⟩ = Σ conj(y_i) x_i for landmarks read as complex
    numbers (shape (..., k, 2) → two (...) arrays). Written in real arithmetic so that the
    imaginary part of ⟨x, x⟩ is exactly 0 (a fused complex multiply leaves ~1e-17)."""
    real = np.sum(y[..., 0] * x[..., 0] + y[..., 1] * x[..., 1], axis=-1)
    imaginary = np.sum(y[..., 0] * x[..., 1] - y[..., 1] * x[..., 0], axis=-1)
    return real, imaginary


def _rotated(y: FloatArray, cos_angle: FloatArray, sin_angle: FloatArray) -> FloatArray:
    """Landmarks y (..., k, 2) multiplied by the complex number cos + i·sin (per leading index)."""
    c, s = cos_angle[..., None], sin_angle[..., None]
    return np.stack((c * y[..., 0] - s * y[..., 1], s * y[..., 0] + c * y[..., 1]), axis=-1)


def _frobenius(residual: FloatArray) -> FloatArray:
    return np.sqrt(np.sum(residual**2, axis=(-2, -1)))


def procrustes_distance(X: ArrayLike, Y: ArrayLike) -> FloatArray:
    """Size-and-shape Procrustes distance d_P (m): paper B's formation distortion (geometry.md).

    d(X, Y) = min over Γ ∈ SO(2) of ‖H X − H Y Γ‖_F with H the Helmert sub-matrix. With the
    centred configurations as complex vectors x, y this is
    √(‖x‖² + ‖y‖² − 2 |⟨y, x⟩|), attained at the rotation e^{iα} = ⟨y, x⟩ / |⟨y, x⟩|.
    The residual ‖x − e^{iα} y‖ is evaluated directly, which equals that square root but keeps
    full precision near 0 (the subtraction form loses half the digits there).

    Args:
        X, Y: configurations of k landmarks (m), shapes (..., k, 2), broadcastable.

    Returns:
        d_P, shape (...) (m). Symmetric, zero for congruent configurations.
    """
    x, _ = _centred(X)
    y, _ = _centred(Y)
    _check_same_landmarks(x, y)
    inner_real, inner_imaginary = _complex_inner(y, x)
    magnitude = np.hypot(inner_real, inner_imaginary)
    # ⟨y, x⟩ = 0 (e.g. a degenerate y): every rotation is optimal; take the identity.
    positive = magnitude > 0.0
    safe = np.where(positive, magnitude, 1.0)
    cos_angle = np.where(positive, inner_real / safe, 1.0)
    sin_angle = np.where(positive, inner_imaginary / safe, 0.0)
    return _frobenius(x - _rotated(y, cos_angle, sin_angle))


def full_procrustes_distance(X: ArrayLike, Y: ArrayLike) -> FloatArray:
    """Full (scale-free, shape-only) Procrustes distance sin ρ ∈ [0, 1] (Dryden & Mardia).

    cos ρ = |⟨x, y⟩| / (‖x‖ ‖y‖) on the centred configurations. sin ρ is evaluated as the
    residual ‖u − ⟨w, u⟩ w‖ of the unit-size u = x/‖x‖ projected onto the complex line of
    w = y/‖y‖ (the best rotation AND scale), which equals √(1 − cos²ρ) without its cancellation.

    Degenerate configurations (all points coincident up to rounding) have no shape: the distance
    is 0 if both are degenerate and 1 (the maximum) if only one is. Never NaN for finite input.

    Args:
        X, Y: configurations of k landmarks, shapes (..., k, 2), broadcastable (any unit).

    Returns:
        sin ρ, shape (...), dimensionless.
    """
    x, x_scale = _centred(X)
    y, y_scale = _centred(Y)
    _check_same_landmarks(x, y)
    eps = np.finfo(float).eps
    x_size, y_size = _frobenius(x), _frobenius(y)
    x_degenerate = x_size <= _DEGENERATE_ULPS * eps * x_scale
    y_degenerate = y_size <= _DEGENERATE_ULPS * eps * y_scale
    u = x / np.where(x_degenerate, 1.0, x_size)[..., None, None]
    w = y / np.where(y_degenerate, 1.0, y_size)[..., None, None]
    projection_real, projection_imaginary = _complex_inner(w, u)  # ⟨w, u⟩
    sine = np.minimum(_frobenius(u - _rotated(w, projection_real, projection_imaginary)), 1.0)
    both = x_degenerate & y_degenerate
    return np.where(x_degenerate | y_degenerate, np.where(both, 0.0, 1.0), sine)
