"""The numpy forms of the compiled leader laws, kept as the references the compiled laws are
tested against (tests/test_leader_law.py): ``leader_slip`` as written on the view's arrays
with the paths' numpy queries and 2x2 solves, and Kanayama's tracking law on the numpy
reference of the path."""

import math

import numpy as np

from baselines import models
from baselines.relative import dot


def numpy_leader_slip(policy, view, segment):
    """LeaderSlip's torques (B, 2) and the segment after the switch rule, in numpy."""
    kp, kv, ki = policy.gains
    k0, k1 = policy.speed_gains
    path = policy.path.paths[0]
    point, velocity = view.look_ahead[:, 0], view.look_ahead_velocity[:, 0]
    segment = path.advance(point, segment)
    q = path.query(point, segment)
    h1, curvature = q.lateral, q.curvature
    tangent, normal = models.unit(q.heading), models.normal(q.heading)
    along = dot(tangent, velocity)
    h1_dot = dot(normal, velocity)
    shrink = 1.0 - curvature * h1
    heading = view.heading[:, 0]
    robot = view.robot
    terms = models.slip_jerk(heading, view.velocity[:, 0], view.turn_rate[:, 0],
                             view.wheel_speeds[:, 0], view.mu[:, 0], robot,
                             view.traction)  # fmt: skip
    acc = terms.acceleration
    arc_rate = along / shrink
    h1_ddot = dot(normal, acc) - curvature * along * arc_rate
    along_dot = dot(tangent, acc) + curvature * arc_rate * h1_dot
    curvature_terms = -curvature * arc_rate * dot(tangent, acc) - curvature * (
        2 * along * along_dot / shrink + along**2 * curvature * h1_dot / shrink**2
    )
    v0 = view.forward_speed[:, 0]
    wanted_h1 = -ki * h1_ddot - kv * h1_dot - kp * h1
    wanted_h2 = -k1 * terms.forward_acceleration - k0 * (v0 - view.leader_speed)
    rhs = np.stack([wanted_h1 - dot(normal, terms.jerk.drift) - curvature_terms,
                    wanted_h2 - terms.speed_acceleration.drift[:, 0]], axis=-1)  # fmt: skip
    # decoupling rows on (Ḟ1, Ḟ2): n̂ᵀQ with n̂·n floored, and (1/M, 1/M)
    along_body = dot(normal, models.unit(heading)) / robot.mass
    turning = robot.look_ahead * robot.half_axle / robot.inertia
    aligned = turning * np.maximum(dot(normal, models.normal(heading)), policy.min_alignment)
    rows = np.zeros((view.batch_size, 2, 2))
    rows[:, 0, 0], rows[:, 0, 1] = along_body + aligned, along_body - aligned
    rows[:, 1, :] = 1.0 / robot.mass
    torque = models.damped_torques(rows, terms.torque_gain, terms.torque_gain_at_zero_slip, rhs,
                                   policy.traction_damping)  # fmt: skip
    bound = robot.torque_max
    return np.clip(np.nan_to_num(torque), -bound, bound), segment


def tracking_command(
    pose: np.ndarray, reference: np.ndarray, gains: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kanayama's unclipped law.

    Args:
        pose: (..., 3) robot (x, y, θ) of the axle centre (m, m, rad).
        reference: (..., 5) (x_r, y_r, θ_r, v_r, ω_r) (m, m, rad, m/s, rad/s).
        gains: (k_x 1/s, k_y 1/m², k_θ 1/m).

    Returns:
        (v (...) m/s, ω (...) rad/s, error (..., 3) = (e_x, e_y, e_θ) in the robot frame).
    """
    k_x, k_y, k_theta = gains
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    dx, dy = reference[..., 0] - x, reference[..., 1] - y
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    e_x = cos_t * dx + sin_t * dy
    e_y = -sin_t * dx + cos_t * dy
    e_theta = math.pi - np.mod(math.pi - (reference[..., 2] - theta), 2.0 * math.pi)
    v_r, w_r = reference[..., 3], reference[..., 4]
    v = v_r * np.cos(e_theta) + k_x * e_x
    w = w_r + v_r * (k_y * e_y + k_theta * np.sin(e_theta))
    return v, w, np.stack((e_x, e_y, e_theta), axis=-1)


def numpy_kanayama(policy, view):
    """Kanayama's (B, 1, 2) clipped command, (B, 3) error and (B, 2) unclipped command."""
    ref = policy.path.reference(view.time, view.path_index)
    reference = np.stack((ref.x, ref.y, ref.heading, ref.speed, ref.turn_rate), axis=-1)
    heading = view.heading[:, 0]
    point = view.position[:, 0]
    if view.plant != "kinematic":  # the unicycle point is the axle centre P0
        d = view.robot.com_offset
        point = point - d * np.stack((np.cos(heading), np.sin(heading)), axis=-1)
    pose = np.concatenate((point, heading[:, None]), axis=-1)
    v, w, error = tracking_command(pose, reference, policy.gains)
    command = np.empty((view.batch_size, 1, 2))
    command[:, 0, 0] = np.clip(v, policy.min_speed, policy.max_speed)
    command[:, 0, 1] = np.clip(w, -policy.max_turn_rate, policy.max_turn_rate)
    return command, error, np.stack((v, w), axis=-1)
