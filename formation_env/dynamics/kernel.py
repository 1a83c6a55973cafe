"""The compiled batched stepper: every robot of every formation through every physics substep of
one control step in ONE call (DESIGN: the only hot path).

State array (batch, robot, 8): the plant's fields first (kinematic 3, rigid 5, slip 8), the rest
unused. Actions (batch, robot, 2) are either wheel torques (N·m) or unicycle commands (v, ω),
per robot (``modes``); commands on the dynamic plants go through the wheel-speed PI loop, run at
the physics rate with the torque held over each substep (a 1 kHz digital motor controller).
"""

from __future__ import annotations

from numba import njit, prange

from formation_env.dynamics.kinematic import exact_step_compiled
from formation_env.dynamics.rigid import rigid_rhs_compiled
from formation_env.dynamics.slip import slip_rhs_compiled
from formation_env.params import (
    COM_OFFSET,
    CURVATURE,
    HALF_AXLE,
    INERTIA,
    MASS,
    PI_KI,
    PI_KP,
    SHAPE,
    SPEED_MAX,
    STIFFNESS,
    TORQUE_MAX,
    TURN_RATE_MAX,
    VELOCITY_EPSILON,
    WHEEL_INERTIA,
    WHEEL_RADIUS,
)

KINEMATIC, RIGID, SLIP = 0, 1, 2
PLANTS = {"kinematic": KINEMATIC, "rigid": RIGID, "slip": SLIP}
STATE_SIZE = {KINEMATIC: 3, RIGID: 5, SLIP: 8}
TORQUE, UNICYCLE = 0, 1
ACTION_TYPES = {"torque": TORQUE, "unicycle": UNICYCLE}
STATE_WIDTH = 8


@njit(cache=True, inline="always")
def _clip(value, bound):
    return min(max(value, -bound), bound)


@njit(cache=True, inline="always")
def _wheel_torques(mode, a0, a1, w1, w2, integral1, integral2, p, dt):
    """(τ1, τ2, integral1, integral2): the action itself, or the PI loop's output for (v, ω)."""
    tau_max = p[TORQUE_MAX]
    if mode == TORQUE:
        return _clip(a0, tau_max), _clip(a1, tau_max), integral1, integral2
    v = _clip(a0, p[SPEED_MAX])
    omega = _clip(a1, p[TURN_RATE_MAX])
    radius, half_axle = p[WHEEL_RADIUS], p[HALF_AXLE]
    error1 = (v + half_axle * omega) / radius - w1
    error2 = (v - half_axle * omega) / radius - w2
    kp, ki = p[PI_KP], p[PI_KI]
    # Anti-windup: the integral term alone never exceeds the torque bound.
    integral1 = _clip(integral1 + error1 * dt, tau_max / ki) if ki > 0 else 0.0
    integral2 = _clip(integral2 + error2 * dt, tau_max / ki) if ki > 0 else 0.0
    tau1 = _clip(kp * error1 + ki * integral1, tau_max)
    tau2 = _clip(kp * error2 + ki * integral2, tau_max)
    return tau1, tau2, integral1, integral2


@njit(cache=True, inline="always")
def _rigid_derivative(s, tau1, tau2, p):
    return rigid_rhs_compiled(
        s[2], s[3], s[4], tau1, tau2, p[MASS], p[INERTIA], p[WHEEL_INERTIA], p[WHEEL_RADIUS],
        p[HALF_AXLE], p[COM_OFFSET],
    )  # fmt: skip


@njit(cache=True, inline="always")
def _slip_derivative(s, tau1, tau2, p, mu):
    return slip_rhs_compiled(
        s[2], s[3], s[4], s[5], s[6], s[7], tau1, tau2, p[MASS], p[INERTIA], p[WHEEL_INERTIA],
        p[WHEEL_RADIUS], p[HALF_AXLE], p[COM_OFFSET], p[STIFFNESS], p[SHAPE], p[CURVATURE],
        p[VELOCITY_EPSILON], mu,
    )  # fmt: skip


@njit(cache=True, inline="always")
def _axpy5(s, k, h):
    return (s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2], s[3] + h * k[3], s[4] + h * k[4])


@njit(cache=True, inline="always")
def _axpy8(s, k, h):
    return (
        s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2], s[3] + h * k[3],
        s[4] + h * k[4], s[5] + h * k[5], s[6] + h * k[6], s[7] + h * k[7],
    )  # fmt: skip


@njit(cache=True, inline="always")
def _rigid_substep(s, tau1, tau2, p, dt, rk4):
    k1 = _rigid_derivative(s, tau1, tau2, p)
    if not rk4:
        return _axpy5(s, k1, dt)
    k2 = _rigid_derivative(_axpy5(s, k1, 0.5 * dt), tau1, tau2, p)
    k3 = _rigid_derivative(_axpy5(s, k2, 0.5 * dt), tau1, tau2, p)
    k4 = _rigid_derivative(_axpy5(s, k3, dt), tau1, tau2, p)
    h = dt / 6.0
    return (
        s[0] + h * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        s[1] + h * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        s[2] + h * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        s[3] + h * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        s[4] + h * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
    )


@njit(cache=True, inline="always")
def _slip_substep(s, tau1, tau2, p, mu, dt, rk4):
    k1 = _slip_derivative(s, tau1, tau2, p, mu)
    if not rk4:
        return _axpy8(s, k1, dt)
    k2 = _slip_derivative(_axpy8(s, k1, 0.5 * dt), tau1, tau2, p, mu)
    k3 = _slip_derivative(_axpy8(s, k2, 0.5 * dt), tau1, tau2, p, mu)
    k4 = _slip_derivative(_axpy8(s, k3, dt), tau1, tau2, p, mu)
    h = dt / 6.0
    return (
        s[0] + h * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        s[1] + h * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        s[2] + h * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        s[3] + h * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        s[4] + h * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        s[5] + h * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        s[6] + h * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        s[7] + h * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
    )


@njit(cache=True, inline="always")
def _advance_robot(plant, st, act, integ, torque_out, p, mu, mode, dt, substeps, rk4):
    """Advance one robot's row ``st`` in place through one control step."""
    a0, a1 = act[0], act[1]
    if plant == KINEMATIC:
        v = _clip(a0, p[SPEED_MAX])
        omega = _clip(a1, p[TURN_RATE_MAX])
        st[0], st[1], st[2] = exact_step_compiled(st[0], st[1], st[2], v, omega, dt * substeps)
        torque_out[0], torque_out[1] = 0.0, 0.0
        return
    i1, i2 = integ[0], integ[1]
    sum1, sum2 = 0.0, 0.0
    if plant == RIGID:
        s5 = (st[0], st[1], st[2], st[3], st[4])
        for _ in range(substeps):
            tau1, tau2, i1, i2 = _wheel_torques(mode, a0, a1, s5[3], s5[4], i1, i2, p, dt)
            s5 = _rigid_substep(s5, tau1, tau2, p, dt, rk4)
            sum1 += tau1
            sum2 += tau2
        for i in range(5):
            st[i] = s5[i]
    else:
        s8 = (st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7])
        for _ in range(substeps):
            tau1, tau2, i1, i2 = _wheel_torques(mode, a0, a1, s8[6], s8[7], i1, i2, p, dt)
            s8 = _slip_substep(s8, tau1, tau2, p, mu, dt, rk4)
            sum1 += tau1
            sum2 += tau2
        for i in range(8):
            st[i] = s8[i]
    integ[0], integ[1] = i1, i2
    torque_out[0], torque_out[1] = sum1 / substeps, sum2 / substeps


@njit(cache=True, inline="always")
def _healthy(plant, st, limit_position, limit_speed):
    """Finite and within the absurdity limits (NaN compares False, so it fails here)."""
    if not (abs(st[0]) < limit_position and abs(st[1]) < limit_position and abs(st[2]) < 1e9):
        return False
    size = 8 if plant == SLIP else (5 if plant == RIGID else 3)
    for i in range(3, size):
        if not abs(st[i]) < limit_speed:
            return False
    return True


def _control_step(
    plant, state, actions, modes, integrals, applied_torque, params, mu, dt, substeps, rk4,
    limit_position, limit_speed, diverged,
):  # fmt: skip
    """One control step for the whole batch, in place. A formation whose state turns non-finite
    or absurd is restored to its state at the start of the step and flagged in ``diverged``;
    flagged formations are frozen (not integrated) until reset."""
    batch, robots = state.shape[0], state.shape[1]
    for b in prange(batch):
        if diverged[b]:
            continue
        start = state[b].copy()
        start_integrals = integrals[b].copy()
        healthy = True
        for r in range(robots):
            _advance_robot(
                plant, state[b, r], actions[b, r], integrals[b, r], applied_torque[b, r],
                params[b, r], mu[b, r], modes[r], dt, substeps, rk4,
            )  # fmt: skip
            healthy = healthy and _healthy(plant, state[b, r], limit_position, limit_speed)
        if not healthy:
            state[b] = start
            integrals[b] = start_integrals
            diverged[b] = True


control_step_serial = njit(cache=True)(_control_step)
control_step_parallel = njit(cache=True, parallel=True)(_control_step)
PARALLEL_MIN_BATCH = 32
"""Below this batch size the thread start-up costs more than it saves: run serially."""
