"""The robot models the model-based laws invert, written as maps AFFINE in the wheel torques.

Both give the motion of a robot's look-ahead point P = Pc + L·u (u = (cos φ, sin φ), n its left
normal), from the measured motion of the robot, as ``gain @ τ + drift``:

- :func:`rigid_acceleration` — the no-slip model: P̈ = [u, L_F n] (v̇0, φ̈) + v0 φ̇ n − L_F φ̇² u,
  with (v̇0, φ̈) affine in τ (the reduced dynamics written in (v0, φ̇)); L_F = L + d from P0.
- :func:`slip_jerk` — the slip model: the forces depend on the state only, so P̈ is known and τ first
  appears in P⃛, through Ḟ_i = F'(sr_i)·ṡr_i and ω̇_i = (τ_i − r F_i)/Iw.

Derivations: docs/controllers.md.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from formation_env.dynamics.traction import magic_formula, magic_formula_slope
from formation_env.params import GRAVITY, RobotParams, TractionParams


def unit(heading: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(heading), np.sin(heading)], axis=-1)


def normal(heading: np.ndarray) -> np.ndarray:
    return np.stack([-np.sin(heading), np.cos(heading)], axis=-1)


def _columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The (..., 2, 2) matrix with columns a and b."""
    return np.stack([a, b], axis=-1)


class Affine(NamedTuple):
    """y = gain @ τ + drift; gain (..., m, 2), drift (..., m)."""

    gain: np.ndarray
    drift: np.ndarray


def rigid_body_acceleration(
    forward_speed: np.ndarray, turn_rate: np.ndarray, robot: RobotParams
) -> Affine:
    """(v̇0, φ̈) of the no-slip model as an affine map of τ:
    (M + 2Iw/r²) v̇0 = (τ1 + τ2)/r + M d φ̇²,  (I + M d² + 2Iw b²/r²) φ̈ = b(τ1 − τ2)/r − M d v0 φ̇."""
    M, I, Iw = robot.mass, robot.inertia, robot.wheel_inertia
    r, b, d = robot.wheel_radius, robot.half_axle, robot.com_offset
    mass = M + 2 * Iw / r**2
    inertia = I + M * d**2 + 2 * Iw * b**2 / r**2
    row_v = np.array([1.0, 1.0]) / (r * mass)
    row_w = np.array([1.0, -1.0]) * b / (r * inertia)
    gain = np.broadcast_to(np.stack([row_v, row_w]), (*np.shape(forward_speed), 2, 2))
    drift = np.stack(
        [M * d * turn_rate**2 / mass, -M * d * forward_speed * turn_rate / inertia], axis=-1
    )
    return Affine(gain, drift)


def rigid_acceleration(
    heading: np.ndarray, forward_speed: np.ndarray, turn_rate: np.ndarray, robot: RobotParams
) -> Affine:
    """P̈ of the look-ahead point under the no-slip model, affine in τ (gain (..., 2, 2))."""
    offset = robot.look_ahead + robot.com_offset
    u, n = unit(heading), normal(heading)
    geometry = _columns(u, offset * n)  # P̈ = geometry @ (v̇0, φ̈) + centripetal
    body = rigid_body_acceleration(forward_speed, turn_rate, robot)
    centripetal = (forward_speed * turn_rate)[..., None] * n - (offset * turn_rate**2)[
        ..., None
    ] * u
    gain = geometry @ body.gain
    drift = np.einsum("...ij,...j->...i", geometry, body.drift) + centripetal
    return Affine(gain, drift)


class SlipTerms(NamedTuple):
    """Model 1.3 at the measured state: what the third-order laws need."""

    acceleration: np.ndarray  # (..., 2) P̈, known (state-dependent only)
    jerk: Affine  # P⃛ = jerk.gain @ τ + jerk.drift, gain (..., 2, 2)
    speed_acceleration: Affine  # v̈0 = gain @ τ + drift, gain (..., 1, 2)
    forward_acceleration: np.ndarray  # (...) v̇0
    turn_acceleration: np.ndarray  # (...) φ̈
    torque_gain: np.ndarray  # (..., 2) ∂Ḟ_i/∂τ_i = F'(sr_i) r/(D_i Iw)
    torque_gain_at_zero_slip: np.ndarray  # (..., 2) the same with F'(0)
    wheel_geometry: np.ndarray  # (..., 2, 2) Q: P⃛ = Q @ (Ḟ1, Ḟ2) + ...


def _speed_floor(v: np.ndarray, v_eps: float) -> tuple[np.ndarray, np.ndarray]:
    """D = max(|v|, v_eps) and dD/dv (sign(v) above the floor, 0 below)."""
    floor = np.maximum(np.abs(v), v_eps)
    return floor, np.where(np.abs(v) > v_eps, np.sign(v), 0.0)


def slip_jerk(
    heading: np.ndarray,
    velocity: np.ndarray,
    turn_rate: np.ndarray,
    wheel_speeds: np.ndarray,
    mu: np.ndarray,
    robot: RobotParams,
    traction: TractionParams,
) -> SlipTerms:
    """Model 1.3 differentiated once more than the forces: P⃛ and v̈0 affine in τ."""
    M, I, Iw = robot.mass, robot.inertia, robot.wheel_inertia
    r, b, d, L = robot.wheel_radius, robot.half_axle, robot.com_offset, robot.look_ahead
    u, n = unit(heading), normal(heading)
    w = turn_rate
    v0 = np.sum(velocity * u, axis=-1)
    lateral_c = np.sum(velocity * n, axis=-1)  # lateral velocity of Pc
    eta = lateral_c - d * w  # η̇ at P0
    side = np.stack([b * w, -b * w], axis=-1)
    wheel_ground = v0[..., None] + side  # v1, v2
    floor, floor_slope = _speed_floor(wheel_ground, traction.velocity_epsilon)
    slip = (r * wheel_speeds - wheel_ground) / floor
    axle_floor, axle_floor_slope = _speed_floor(v0, traction.velocity_epsilon)
    angle = np.arctan2(eta, axle_floor)
    wheel_peak = (mu * M * GRAVITY / 2)[..., None]
    force = magic_formula(slip, traction, wheel_peak)
    slope = magic_formula_slope(slip, traction, wheel_peak)
    lateral_peak = mu * M * GRAVITY
    force3 = -magic_formula(angle, traction, lateral_peak)
    slope3 = -magic_formula_slope(angle, traction, lateral_peak)  # dF3/dsa
    total = force[..., 0] + force[..., 1]
    # accelerations (state-dependent only)
    pc_acc = (total[..., None] * u + force3[..., None] * n) / M
    turn_acc = ((force[..., 0] - force[..., 1]) * b - force3 * d) / I
    v0_dot = total / M + w * lateral_c
    lateral_c_dot = force3 / M - w * v0
    eta_dot = lateral_c_dot - d * turn_acc
    acceleration = pc_acc + (L * turn_acc)[..., None] * n - (L * w**2)[..., None] * u
    # slip-ratio rates: ṡr = (r ω̇ − v̇)/D − (r ω − v) Ḋ/D², with ω̇ = (τ − r F)/Iw
    ground_dot = v0_dot[..., None] + np.stack([b * turn_acc, -b * turn_acc], axis=-1)
    per_torque = r / (floor * Iw)
    slip_rate_free = (
        -(r * r * force / Iw + ground_dot) / floor
        - (r * wheel_speeds - wheel_ground) * floor_slope * ground_dot / floor**2
    )
    torque_gain = slope * per_torque  # ∂Ḟ_i/∂τ_i
    force_rate_free = slope * slip_rate_free  # Ḟ_i at τ = 0
    zero_slope = traction.stiffness * traction.shape * wheel_peak  # F'(0) = B C D
    # slip-angle rate and Ḟ3 (no τ in it)
    axle_floor_dot = axle_floor_slope * v0_dot
    angle_dot = (axle_floor * eta_dot - eta * axle_floor_dot) / (eta**2 + axle_floor**2)
    force3_dot = slope3 * angle_dot
    # P⃛ = p⃛c + L φ⃛ n − 3 L φ̇ φ̈ u − L φ̇³ n
    q1 = u / M + (L * b / I) * n
    q2 = u / M - (L * b / I) * n
    geometry = _columns(q1, q2)
    rest = (
        (force3_dot[..., None] * n + (w * total)[..., None] * n - (w * force3)[..., None] * u) / M
        - (L * force3_dot * d / I)[..., None] * n
        - (3 * L * w * turn_acc)[..., None] * u
        - (L * w**3)[..., None] * n
    )
    jerk = Affine(
        geometry * torque_gain[..., None, :],
        np.einsum("...ij,...j->...i", geometry, force_rate_free) + rest,
    )
    # v̈0 = (Ḟ1 + Ḟ2)/M + φ̈ v_lat,c + φ̇ v̇_lat,c
    speed = Affine(
        (torque_gain / M)[..., None, :],
        (
            (force_rate_free[..., 0] + force_rate_free[..., 1]) / M
            + turn_acc * lateral_c
            + w * lateral_c_dot
        )[..., None],
    )
    return SlipTerms(
        acceleration=acceleration,
        jerk=jerk,
        speed_acceleration=speed,
        forward_acceleration=v0_dot,
        turn_acceleration=turn_acc,
        torque_gain=torque_gain,
        torque_gain_at_zero_slip=zero_slope * per_torque,
        wheel_geometry=geometry,
    )


def damped_torques(
    geometry_rows: np.ndarray,
    torque_gain: np.ndarray,
    zero_slip_gain: np.ndarray,
    wanted: np.ndarray,
    damping: float,
) -> np.ndarray:
    """Solve  rows @ diag(g) τ = wanted  with the traction gains g inverted in damped form,
    g / (g² + λ²), λ = damping × g(0): the torque → Ḟ gain vanishes at peak slip and changes
    sign beyond it (the guard of docs/controllers.md)."""
    force_rates = np.linalg.solve(geometry_rows, wanted[..., None])[..., 0]
    lam = damping * zero_slip_gain
    return force_rates * torque_gain / (torque_gain**2 + lam**2)


def traction_row(traction: TractionParams) -> np.ndarray:
    """(B, C, E, v_eps) of a TractionParams, the ``traction`` row the compiled
    slip-model laws read (baselines/lpsi_compiled.py)."""
    return np.array([traction.stiffness, traction.shape, traction.curvature,
                     traction.velocity_epsilon])  # fmt: skip


def model_row(robot: RobotParams) -> np.ndarray:
    """(M, I, Iw, r, b, d, L, τ_max) of a RobotParams, the ``model`` row the
    compiled model-based laws read (leader_io, lpsi_io, lpsi_slip)."""
    values = (robot.mass, robot.inertia, robot.wheel_inertia, robot.wheel_radius)
    return np.array(values + (robot.half_axle, robot.com_offset, robot.look_ahead,
                              robot.torque_max))  # fmt: skip
