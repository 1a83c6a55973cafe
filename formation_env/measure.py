"""The compiled measurement of a batch: what :func:`formation_env.observe.formation_view` reads
(two buffers, the fields of a FormationView are views into them) and the follower observation
vector, one numba call each.

The definitions are those of :mod:`formation_env.dynamics.quantities` (planar motion, the
look-ahead point's velocity and acceleration) and :mod:`formation_env.geometry` (l, ψ, γ),
written per robot in scalar code, so that a control step at batch 1 costs microseconds instead
of the ~250 small numpy calls of the array version (tests/test_measure.py compares the two).

Accelerations are the true ones under the held inputs: the plant's right-hand side with each
robot's OWN (possibly randomised) parameters, the same function the integrator steps.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from formation_env import observation_spec
from formation_env.dynamics.kernel import KINEMATIC, RIGID, SLIP  # the plant codes
from formation_env.dynamics.rigid import rigid_rhs_compiled
from formation_env.dynamics.slip import slip_rhs_compiled
from formation_env.geometry_compiled import wrap
from formation_env.params import (
    COM_OFFSET,
    CURVATURE,
    HALF_AXLE,
    INERTIA,
    MASS,
    SHAPE,
    STIFFNESS,
    VELOCITY_EPSILON,
    WHEEL_INERTIA,
    WHEEL_RADIUS,
    RobotParams,
    TractionParams,
)
from formation_env.params import LOOK_AHEAD as LOOK_AHEAD_PARAMETER

# Channels of the motion buffer (B, R, MOTION_CHANNELS) that :func:`measure` fills.
POSITION, HEADING, VELOCITY, TURN_RATE, FORWARD_SPEED, TURN_ACCELERATION = 0, 2, 3, 5, 6, 7
WHEEL_SPEEDS, LOOK_AHEAD, LOOK_AHEAD_VELOCITY, LOOK_AHEAD_ACCELERATION = 8, 10, 12, 14
APPLIED_TORQUE, LAST_ACTION, MU = 16, 18, 20
MOTION_CHANNELS = 21
# Channels of the error buffer (B, F, 3): l, ψ, γ of every follower.
DISTANCE, BEARING, RELATIVE_HEADING = 0, 1, 2

# Observation entries (formation_env.observation_spec, the one declaration), by position in
# their block; the option blocks follow the always-present one at run-time offsets.
_at = observation_spec.position
DISTANCE_ERROR, BEARING_ERROR = _at("distance_error"), _at("bearing_error")
DISTANCE_RATE, BEARING_RATE = _at("distance_rate"), _at("bearing_rate")
SIN_GAMMA, COS_GAMMA = _at("sin_relative_heading"), _at("cos_relative_heading")
OWN_SPEED, OWN_TURN_RATE = _at("forward_speed"), _at("turn_rate")
OWN_LATERAL, OWN_WHEEL_RIGHT = _at("lateral_velocity"), _at("wheel_speed_right")
OWN_WHEEL_LEFT, LEADER_SPEED = _at("wheel_speed_left"), _at("leader_speed")
LEADER_TURN_RATE = _at("leader_turn_rate")
LEADER_ACCELERATION_X = _at("leader_acceleration_x")
LEADER_ACCELERATION_Y = _at("leader_acceleration_y")
LEADER_TURN_ACCELERATION = _at("leader_turn_acceleration")
OWN_DISTANCE, SIN_BEARING, COS_BEARING = _at("distance"), _at("sin_bearing"), _at("cos_bearing")
SLIP_RATIO_RIGHT, SLIP_RATIO_LEFT = _at("slip_ratio_right"), _at("slip_ratio_left")
SLIP_ANGLE, TRUE_MU = _at("slip_angle"), _at("true_mu")
BASE_SIZE = len(observation_spec.block(None))
SLIP_SIZE = len(observation_spec.block("slip_signals"))
MU_SIZE = len(observation_spec.block("true_mu"))


@njit(cache=True)
def measure(sim, motion, errors):
    """Fill ``motion`` (B, R, MOTION_CHANNELS) with the motion of every robot and ``errors``
    (B, R − 1, 3) with (l, ψ, γ) of every follower, from ``sim`` (a
    :class:`formation_env.sim.SimArrays`: the states, the held inputs, μ, the parameters and
    the tree)."""
    plant, state, last_action, applied_torque = (
        sim.plant,
        sim.state,
        sim.last_action,
        sim.applied_torque,
    )
    mu, params, parents = sim.mu, sim.params, sim.parents
    batch, robots = state.shape[0], state.shape[1]
    for b in range(batch):
        for r in range(robots):
            s, p, m = state[b, r], params[b, r], motion[b, r]
            phi = s[2]
            c, sn = math.cos(phi), math.sin(phi)
            radius, half_axle, offset = p[WHEEL_RADIUS], p[HALF_AXLE], p[COM_OFFSET]
            w1 = w2 = 0.0
            if plant == KINEMATIC:
                v0, w = last_action[b, r, 0], last_action[b, r, 1]
                vx, vy = v0 * c, v0 * sn
                ax, ay, w_dot = -v0 * w * sn, v0 * w * c, 0.0
            elif plant == RIGID:
                w1, w2 = s[3], s[4]
                v0 = radius * (w1 + w2) / 2.0
                w = radius * (w1 - w2) / (2.0 * half_axle)
                vx, vy = v0 * c - offset * w * sn, v0 * sn + offset * w * c
                d = rigid_rhs_compiled(
                    phi, w1, w2, applied_torque[b, r, 0], applied_torque[b, r, 1],
                    p[MASS], p[INERTIA], p[WHEEL_INERTIA], radius, half_axle, offset,
                )  # fmt: skip
                v0_dot = radius * (d[3] + d[4]) / 2.0
                w_dot = radius * (d[3] - d[4]) / (2.0 * half_axle)
                # Pc = P0 + d u: p̈c = v̇0 u + v0 φ̇ n + d φ̈ n − d φ̇² u
                along = v0_dot - offset * w * w
                across = v0 * w + offset * w_dot
                ax, ay = along * c - across * sn, along * sn + across * c
            else:
                vx, vy, w, w1, w2 = s[3], s[4], s[5], s[6], s[7]
                v0 = vx * c + vy * sn
                d = slip_rhs_compiled(
                    phi, vx, vy, w, w1, w2, applied_torque[b, r, 0], applied_torque[b, r, 1],
                    p[MASS], p[INERTIA], p[WHEEL_INERTIA], radius, half_axle, offset,
                    p[STIFFNESS], p[SHAPE], p[CURVATURE], p[VELOCITY_EPSILON], mu[b, r],
                )  # fmt: skip
                ax, ay, w_dot = d[3], d[4], d[5]
            look = p[LOOK_AHEAD_PARAMETER]
            m[POSITION], m[POSITION + 1] = s[0], s[1]
            m[HEADING] = phi
            m[VELOCITY], m[VELOCITY + 1] = vx, vy
            m[TURN_RATE], m[FORWARD_SPEED], m[TURN_ACCELERATION] = w, v0, w_dot
            m[WHEEL_SPEEDS], m[WHEEL_SPEEDS + 1] = w1, w2
            m[LOOK_AHEAD], m[LOOK_AHEAD + 1] = s[0] + look * c, s[1] + look * sn
            m[LOOK_AHEAD_VELOCITY] = vx - look * w * sn
            m[LOOK_AHEAD_VELOCITY + 1] = vy + look * w * c
            m[LOOK_AHEAD_ACCELERATION] = ax - look * w_dot * sn - look * w * w * c
            m[LOOK_AHEAD_ACCELERATION + 1] = ay + look * w_dot * c - look * w * w * sn
            m[APPLIED_TORQUE] = applied_torque[b, r, 0]
            m[APPLIED_TORQUE + 1] = applied_torque[b, r, 1]
            m[LAST_ACTION], m[LAST_ACTION + 1] = last_action[b, r, 0], last_action[b, r, 1]
            m[MU] = mu[b, r]
        for j in range(1, robots):
            k, m, e = parents[j], motion[b], errors[b, j - 1]
            dx = m[j, LOOK_AHEAD] - m[k, LOOK_AHEAD]
            dy = m[j, LOOK_AHEAD + 1] - m[k, LOOK_AHEAD + 1]
            e[DISTANCE] = math.hypot(dx, dy)
            e[BEARING] = wrap(math.atan2(dy, dx) - m[k, HEADING])
            e[RELATIVE_HEADING] = wrap(m[k, HEADING] + e[BEARING] - m[j, HEADING])


OBSERVATION_OPTIONS = np.dtype(
    [
        ("slip_signals", "?"),  # the slip_signals block
        ("true_mu", "?"),  # the true_mu block
        ("limit", "f8"),  # learner observations are clipped to ±limit (NaN → 0)
        ("com_offset", "f8"),  # d, m (the model the observation is built with)
        ("wheel_radius", "f8"),  # r, m
        ("half_axle", "f8"),  # b, m
        ("velocity_epsilon", "f8"),  # v_eps, m/s
    ]
)
"""The named bundle (a one-element structured array) of the observation's options and model."""


@lru_cache(maxsize=64)
def observation_options(
    robot: RobotParams,
    traction: TractionParams,
    slip_signals: bool,
    true_mu: bool,
    limit: float = math.inf,
) -> np.ndarray:
    """The read-only :data:`OBSERVATION_OPTIONS` bundle (cached: the same array each call)."""
    options = np.zeros(1, dtype=OBSERVATION_OPTIONS)
    options[0] = (
        slip_signals, true_mu, limit, robot.com_offset, robot.wheel_radius, robot.half_axle,
        traction.velocity_epsilon,
    )  # fmt: skip
    options.setflags(write=False)
    return options


@njit(cache=True)
def observations(motion, errors, parents, desired_distance, desired_bearing, plant, options):
    """(B, F, n) follower observations from the buffers of :func:`measure`, entries in the
    order of formation_env.observation_spec; ``options`` an :data:`OBSERVATION_OPTIONS`."""
    batch, followers = errors.shape[0], errors.shape[1]
    out = np.empty((batch, followers, observation_size(options[0])))
    for b in range(batch):
        for f in range(followers):
            _fill(out[b, f], motion[b], errors[b, f], f, parents, desired_distance,
                  desired_bearing, plant, options[0])  # fmt: skip
    return out


@njit(cache=True)
def learner_observations(sim, motion, errors, options, learners, out):
    """The env's observations in one call, into ``out`` (B, F_learn, n) float32:
    :func:`observations` of the followers ``learners``, NaN → 0 and clipped to
    ±``options.limit`` (episode.finite_observations)."""
    batch = errors.shape[0]
    option = options[0]
    size = observation_size(option)
    o = np.empty(size)
    for b in range(batch):
        for i in range(learners.size):
            _fill(o, motion[b], errors[b, learners[i]], learners[i], sim.parents,
                  sim.desired_distance, sim.desired_bearing, sim.plant, option)  # fmt: skip
            for k in range(size):
                out[b, i, k] = finite(o[k], option.limit)


@njit(cache=True, inline="always")
def finite(value, limit):
    """NaN → 0, then clipped to ±limit (the env's observations are always finite)."""
    return 0.0 if value != value else min(max(value, -limit), limit)


@njit(cache=True, inline="always")
def observation_size(option):
    """The size of the built-in observation with one OBSERVATION_OPTIONS record's blocks."""
    return (
        BASE_SIZE + (SLIP_SIZE if option.slip_signals else 0) + (MU_SIZE if option.true_mu else 0)
    )


@njit(cache=True, inline="always")
def _fill(o, motion, e, f, parents, desired_distance, desired_bearing, plant, option):
    """Observation ``o`` of follower ``f`` (robot f + 1) of one formation (``motion`` (R, C),
    its errors ``e`` (3,)); ``option`` one :data:`OBSERVATION_OPTIONS` record."""
    com_offset, wheel_radius = option.com_offset, option.wheel_radius
    half_axle, velocity_epsilon = option.half_axle, option.velocity_epsilon
    me, lead = motion[f + 1], motion[parents[f + 1]]
    rx = me[LOOK_AHEAD] - lead[LOOK_AHEAD]
    ry = me[LOOK_AHEAD + 1] - lead[LOOK_AHEAD + 1]
    qx = me[LOOK_AHEAD_VELOCITY] - lead[LOOK_AHEAD_VELOCITY]
    qy = me[LOOK_AHEAD_VELOCITY + 1] - lead[LOOK_AHEAD_VELOCITY + 1]
    l = max(e[DISTANCE], 1e-9)
    c, s = math.cos(me[HEADING]), math.sin(me[HEADING])
    vx, vy, w = me[VELOCITY], me[VELOCITY + 1], me[TURN_RATE]
    lateral = -s * vx + c * vy
    if plant != KINEMATIC:
        lateral -= com_offset * w
    ax, ay = lead[LOOK_AHEAD_ACCELERATION], lead[LOOK_AHEAD_ACCELERATION + 1]
    o[DISTANCE_ERROR] = e[DISTANCE] - desired_distance[f]
    o[BEARING_ERROR] = wrap(e[BEARING] - desired_bearing[f])
    o[DISTANCE_RATE] = (rx * qx + ry * qy) / l
    o[BEARING_RATE] = (rx * qy - ry * qx) / (l * l) - lead[TURN_RATE]
    o[SIN_GAMMA] = math.sin(e[RELATIVE_HEADING])
    o[COS_GAMMA] = math.cos(e[RELATIVE_HEADING])
    o[OWN_SPEED] = me[FORWARD_SPEED]
    o[OWN_TURN_RATE] = w
    o[OWN_LATERAL] = lateral
    o[OWN_WHEEL_RIGHT], o[OWN_WHEEL_LEFT] = me[WHEEL_SPEEDS], me[WHEEL_SPEEDS + 1]
    o[LEADER_SPEED], o[LEADER_TURN_RATE] = lead[FORWARD_SPEED], lead[TURN_RATE]
    o[LEADER_ACCELERATION_X] = c * ax + s * ay
    o[LEADER_ACCELERATION_Y] = -s * ax + c * ay
    o[LEADER_TURN_ACCELERATION] = lead[TURN_ACCELERATION]
    o[OWN_DISTANCE] = e[DISTANCE]
    o[SIN_BEARING], o[COS_BEARING] = math.sin(e[BEARING]), math.cos(e[BEARING])
    n = BASE_SIZE
    if option.slip_signals:
        if plant == SLIP:
            v0 = c * vx + s * vy
            ground_right, ground_left = v0 + half_axle * w, v0 - half_axle * w
            o[n + SLIP_RATIO_RIGHT] = (wheel_radius * me[WHEEL_SPEEDS] - ground_right) / max(
                abs(ground_right), velocity_epsilon
            )
            o[n + SLIP_RATIO_LEFT] = (wheel_radius * me[WHEEL_SPEEDS + 1] - ground_left) / max(
                abs(ground_left), velocity_epsilon
            )
            o[n + SLIP_ANGLE] = math.atan2(lateral, max(abs(v0), velocity_epsilon))
        else:
            o[n + SLIP_RATIO_RIGHT] = o[n + SLIP_RATIO_LEFT] = o[n + SLIP_ANGLE] = 0.0
        n += SLIP_SIZE
    if option.true_mu:
        o[n + TRUE_MU] = me[MU]
