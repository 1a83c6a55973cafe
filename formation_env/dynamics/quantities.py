"""Maps from plant states to what controllers and metrics need (docs/physics.md, geometry.md).

Every function takes arrays with any leading dimensions. "plant" is "kinematic", "rigid" or
"slip"; the reference point of a state is P0 for the kinematic plant and Pc for the others.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from formation_env.params import RobotParams, TractionParams


class Kinematics(NamedTuple):
    """Planar motion of each robot. Shapes (..., 2) for vectors, (...) for scalars."""

    position: np.ndarray  # reference point (P0 kinematic, Pc dynamic), m
    heading: np.ndarray  # θ or φ, rad
    velocity: np.ndarray  # of the reference point, m/s
    turn_rate: np.ndarray  # rad/s
    forward_speed: np.ndarray  # v0, along the heading, m/s
    lateral_velocity: np.ndarray  # η̇ at P0 (zero without slip), m/s
    axle_centre: np.ndarray  # P0, m


def _unit(heading: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(heading), np.sin(heading)], axis=-1)


def _normal(heading: np.ndarray) -> np.ndarray:
    return np.stack([-np.sin(heading), np.cos(heading)], axis=-1)


def wheel_unicycle(state: np.ndarray, robot: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """(v0, φ̇) implied by the wheel speeds of a rigid/slip state under pure rolling."""
    w1, w2 = state[..., -2], state[..., -1]
    r, b = robot.wheel_radius, robot.half_axle
    return r * (w1 + w2) / 2.0, r * (w1 - w2) / (2.0 * b)


def kinematics(
    state: np.ndarray, plant: str, robot: RobotParams, command: np.ndarray | None = None
) -> Kinematics:
    """Planar motion from a state (..., n). The kinematic plant's velocities are its command
    (v, ω) (..., 2), which must then be given."""
    state = np.asarray(state, dtype=float)
    heading = state[..., 2]
    position = state[..., :2]
    unit = _unit(heading)
    if plant == "kinematic":
        if command is None:
            raise ValueError("kinematics(plant='kinematic') needs the command (v, ω)")
        v0, turn = (
            np.asarray(command, dtype=float)[..., 0],
            np.asarray(command, dtype=float)[..., 1],
        )
        velocity = v0[..., None] * unit
        lateral = np.zeros_like(v0)
        axle = position
    elif plant == "rigid":
        v0, turn = wheel_unicycle(state, robot)
        velocity = v0[..., None] * unit + (robot.com_offset * turn)[..., None] * _normal(heading)
        lateral = np.zeros_like(v0)
        axle = position - robot.com_offset * unit
    elif plant == "slip":
        velocity = state[..., 3:5]
        turn = state[..., 5]
        v0 = np.sum(velocity * unit, axis=-1)
        lateral = np.sum(velocity * _normal(heading), axis=-1) - robot.com_offset * turn
        axle = position - robot.com_offset * unit
    else:
        raise ValueError(f"plant = {plant!r} is not one of ['kinematic', 'rigid', 'slip']")
    return Kinematics(position, heading, velocity, turn, v0, lateral, axle)


def look_ahead_offset(plant: str, robot: RobotParams) -> float:
    """Distance of the look-ahead point from the axle centre P0: L (kinematic) or L + d."""
    return robot.look_ahead if plant == "kinematic" else robot.look_ahead + robot.com_offset


def look_ahead_motion(
    state: np.ndarray,
    state_derivative: np.ndarray,
    plant: str,
    robot: RobotParams,
    command: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, velocity, acceleration) of the look-ahead point P = ref + L (cos, sin)(heading),
    each (..., 2); ``state_derivative`` is the plant's derivative at ``state`` (for the kinematic
    plant the command (v, ω) is held, so the acceleration is the centripetal one)."""
    state = np.asarray(state, dtype=float)
    deriv = np.asarray(state_derivative, dtype=float)
    motion = kinematics(state, plant, robot, command)
    heading, turn = motion.heading, motion.turn_rate
    unit, normal = _unit(heading), _normal(heading)
    if plant == "kinematic":
        v0 = motion.forward_speed
        reference_acceleration = (v0 * turn)[..., None] * normal
        turn_acceleration = np.zeros_like(turn)
    elif plant == "rigid":
        r, b, d = robot.wheel_radius, robot.half_axle, robot.com_offset
        v0 = motion.forward_speed
        v0_dot = r * (deriv[..., 3] + deriv[..., 4]) / 2.0
        turn_acceleration = r * (deriv[..., 3] - deriv[..., 4]) / (2.0 * b)
        # d/dt [v0 u − d φ̇ n]... written for Pc = P0 + d u: ṗc = v0 u + d φ̇ n.
        reference_acceleration = (
            v0_dot[..., None] * unit
            + (v0 * turn)[..., None] * normal
            + (d * turn_acceleration)[..., None] * normal
            - (d * turn * turn)[..., None] * unit
        )
    else:
        reference_acceleration = deriv[..., 3:5]
        turn_acceleration = deriv[..., 5]
    L = robot.look_ahead
    position = motion.position + L * unit
    velocity = motion.velocity + (L * turn)[..., None] * normal
    acceleration = (
        reference_acceleration
        + (L * turn_acceleration)[..., None] * normal
        - (L * turn * turn)[..., None] * unit
    )
    return position, velocity, acceleration


def slip_ratios(state: np.ndarray, robot: RobotParams, traction: TractionParams) -> np.ndarray:
    """Longitudinal slip ratios (..., 2) of a slip state: sr_i = (r ω_i − v_i)/max(|v_i|, v_eps)."""
    motion = kinematics(state, "slip", robot)
    b = robot.half_axle
    wheel_ground = np.stack(
        [motion.forward_speed + b * motion.turn_rate, motion.forward_speed - b * motion.turn_rate],
        axis=-1,
    )
    rolling = robot.wheel_radius * np.asarray(state)[..., 6:8]
    return (rolling - wheel_ground) / np.maximum(np.abs(wheel_ground), traction.velocity_epsilon)


def slip_angle(state: np.ndarray, robot: RobotParams, traction: TractionParams) -> np.ndarray:
    """Lateral slip angle (...) of a slip state: atan2(η̇, max(|v0|, v_eps))."""
    motion = kinematics(state, "slip", robot)
    return np.arctan2(
        motion.lateral_velocity, np.maximum(np.abs(motion.forward_speed), traction.velocity_epsilon)
    )


def rigid_to_slip(state: np.ndarray, robot: RobotParams) -> np.ndarray:
    """The slip-plant state (..., 8) moving exactly as the no-slip state (..., 5) does."""
    state = np.asarray(state, dtype=float)
    motion = kinematics(state, "rigid", robot)
    return np.concatenate(
        [state[..., :3], motion.velocity, motion.turn_rate[..., None], state[..., 3:5]], axis=-1
    )


def slip_to_rigid(state: np.ndarray) -> np.ndarray:
    """(xc, yc, φ, ω1, ω2) of a slip state (its body velocities dropped)."""
    state = np.asarray(state, dtype=float)
    return np.concatenate([state[..., :3], state[..., 6:8]], axis=-1)


def rolling_state(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, speed: np.ndarray, plant: str,
    robot: RobotParams,
) -> np.ndarray:  # fmt: skip
    """A state (..., n) at pose (x, y, heading) of its reference point, moving straight at
    ``speed`` (m/s) with the wheels rolling (no slip): the usual initial condition."""
    x, y, heading, speed = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (x, y, heading, speed))
    )
    if plant == "kinematic":
        return np.stack([x, y, heading], axis=-1)
    wheel = speed / robot.wheel_radius
    rigid = np.stack([x, y, heading, wheel, wheel], axis=-1)
    return rigid if plant == "rigid" else rigid_to_slip(rigid, robot)
