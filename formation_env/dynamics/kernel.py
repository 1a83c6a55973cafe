"""The compiled batched stepper: every robot of every formation through every physics substep of
one control step in ONE call (DESIGN: the only hot path).

State array (batch, robot, 8): the plant's fields first (kinematic 3, rigid 5, slip 8), the rest
unused. Actions (batch, robot, 2) are either wheel torques (N·m) or unicycle commands (v, ω),
per robot (``modes``); commands on the dynamic plants go through the wheel-speed PI loop, run at
the physics rate with the torque held over each substep (a 1 kHz digital motor controller).

Layout (why it is fast): robots are flattened into lanes and processed in chunks of ``LANES``.
Each chunk copies its robots into one 1-D work buffer, row ``k`` of the buffer holding field
``k`` of every lane (structure of arrays), integrates all substeps there, and copies back. Every
access is ``work[ROW * LANES + lane]`` with compile-time rows, so LLVM can prove the rows never
overlap and vectorises the lane loops (the RHS, with the branch-free fast_math functions, runs
4 lanes per 256-bit instruction in one loop for small batches; from WIDE_LANES active lanes on,
the slip plant's RHS runs in phases of 512-bit lane loops, see _make_slip_integrator). Chunks
run in parallel threads for large batches.
"""

from __future__ import annotations

import types

import numpy as np
from numba import njit, prange
from numba import types as nb_types
from numba.extending import intrinsic

from formation_env.dynamics.fast_math import (
    approx_atan,
    approx_sin,
    approx_sincos,
    divide,
    fast_atan,
    fast_sin_wide,
    fast_sincos_wide,
)
from formation_env.dynamics.kinematic import exact_step_compiled
from formation_env.dynamics.rigid import rigid_rhs_compiled
from formation_env.dynamics.slip import slip_rhs_compiled
from formation_env.params import (
    COM_OFFSET,
    CURVATURE,
    GRAVITY,
    HALF_AXLE,
    INERTIA,
    MASS,
    NUM_PARAMS,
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

LANES = 64
"""Robots per chunk (a compile-time constant: it makes the buffer offsets constant)."""
SIMD_ROUND = 4
"""Lane loops run over the active lanes rounded up to this, so a small batch still vectorises."""
WIDE_LANES = 32
"""From this many active lanes on, the slip plant's RHS runs in phases with 512-bit vectors
(_make_slip_integrator), its lanes rounded up to WIDE_ROUND."""
WIDE_ROUND = 8
PARALLEL_MIN_BATCH = 32
"""Below this batch size the thread start-up costs more than it saves: run serially."""

# Rows of the work buffer (each LANES wide). Both dynamic plants use the slip plant's rows: the
# rigid state (xc, yc, φ, ω1, ω2) sits in rows 0, 1, 2, 6, 7 (rows 3-5 unused), so the wheel
# speeds are always rows 6 and 7.
_X = 0  # state, 8 rows
_T = 8  # RK stage input, 8 rows
_K = 16  # RK accumulator, 8 rows
_TAU1, _TAU2 = 24, 25  # wheel torques held over the substep
_I1, _I2 = 26, 27  # PI integrals
_A0, _A1 = 28, 29  # the action
_MODE = 30  # TORQUE or UNICYCLE, as a float
_MU = 31
_SUM1, _SUM2 = 32, 33  # torque sums over the control step
_P = 34  # NUM_PARAMS parameter rows
# Scratch rows of the slip RHS, evaluated phase by phase over all lanes (_slip_phases)
_SIN, _COS = _P + NUM_PARAMS, _P + NUM_PARAMS + 1  # sin φ, cos φ
_Q = _P + NUM_PARAMS + 2  # 3 rows: the magic formula's argument, then its stages, per force
_R_MASS, _R_INERTIA, _R_WHEEL = _Q + 3, _Q + 4, _Q + 5  # 1/m, 1/I, 1/Iw (for fast_math.divide)
_ROWS = _Q + 6


@intrinsic
def _prefer_512_bit(typingctx):
    """Marks the calling function "prefer-vector-width"="512" for LLVM (its default is 256 on
    AVX-512 CPUs; without AVX-512 the attribute changes nothing). llvmlite's attribute set
    admits only known names, so the string attribute goes in through ``set.add``; should a
    later llvmlite refuse that, the function compiles without it (256-bit, the same bits)."""

    def codegen(context, builder, signature, args):
        try:
            set.add(builder.function.attributes, '"prefer-vector-width"="512"')
        except TypeError:
            pass
        return context.get_dummy_value()

    return nb_types.none(), codegen


@njit(cache=True, inline="always")
def _at(row, lane):
    return row * LANES + lane


@njit(cache=True, inline="always")
def _clip(value, bound):
    return min(max(value, -bound), bound)


@njit(cache=True, error_model="numpy")
def _torques(work, lanes, dt):
    """Wheel torques for the substep: the action clipped, or the PI loop's output for (v, ω).
    Anti-windup: the integral term alone never exceeds the torque bound."""
    for i in range(min(lanes, LANES)):
        tau_max = work[_at(_P + TORQUE_MAX, i)]
        radius, half_axle = work[_at(_P + WHEEL_RADIUS, i)], work[_at(_P + HALF_AXLE, i)]
        kp, ki = work[_at(_P + PI_KP, i)], work[_at(_P + PI_KI, i)]
        v = _clip(work[_at(_A0, i)], work[_at(_P + SPEED_MAX, i)])
        omega = _clip(work[_at(_A1, i)], work[_at(_P + TURN_RATE_MAX, i)])
        w1 = work[_at(_X + 6, i)]
        w2 = work[_at(_X + 7, i)]
        error1 = (v + half_axle * omega) / radius - w1
        error2 = (v - half_axle * omega) / radius - w2
        windup = tau_max / ki if ki > 0.0 else 0.0
        integral1 = _clip(work[_at(_I1, i)] + error1 * dt, windup)
        integral2 = _clip(work[_at(_I2, i)] + error2 * dt, windup)
        unicycle = work[_at(_MODE, i)] == UNICYCLE
        tau1 = _clip(kp * error1 + ki * integral1 if unicycle else work[_at(_A0, i)], tau_max)
        tau2 = _clip(kp * error2 + ki * integral2 if unicycle else work[_at(_A1, i)], tau_max)
        work[_at(_I1, i)] = integral1 if unicycle else 0.0
        work[_at(_I2, i)] = integral2 if unicycle else 0.0
        work[_at(_TAU1, i)] = tau1
        work[_at(_TAU2, i)] = tau2
        work[_at(_SUM1, i)] += tau1
        work[_at(_SUM2, i)] += tau2


@njit(cache=True, inline="always")
def _rk_update(work, i, d, final, keep, weight, step):
    """Lane ``i``'s RK bookkeeping with the derivatives ``d`` (8): not final: K = keep·K +
    weight·d, T = X + step·d; final: X = X + step·(K + d)."""
    for j in range(8):
        x, k = work[_at(_X + j, i)], work[_at(_K + j, i)]
        if final:
            work[_at(_X + j, i)] = x + step * (k + d[j])
        else:
            work[_at(_K + j, i)] = keep * k + weight * d[j]
            work[_at(_T + j, i)] = x + step * d[j]


def _compiled_closure(function, variant: str):
    """``njit(cache=True, error_model="numpy")`` of a closure under a qualified name of its own
    (``variant`` appended: one name per closure made). numba names a cached function's machine
    code by its qualified name and a counter that every process starts afresh, so two closures
    of one factory (the exact and the fast_rhs stage, two RK stages, the slip and the rigid
    integrator) compiled in different processes could carry the same symbol; a process that
    loaded both from the cache linked one of them for both (the fast_rhs kernel ran the exact
    RHS: tests/test_kernel.py). Distinct names give distinct symbols. (The closures' own cache
    entries are not reused across processes: numba keys a closure by its cells' pickle, and a
    pickled dispatcher carries a random id; their code is cached inside their module-level
    callers', e.g. ``_advance_chunk_exact``.)"""
    function.__qualname__ = f"{function.__qualname__}_{variant}"
    return njit(cache=True, error_model="numpy")(function)


_LANE_STAGES: dict = {}
"""The one-loop RK stages by (plant RHS, source row, final): the slip plant's default
integrator and its small-batch one share theirs (compiled once, not once per integrator)."""


def _make_integrator(rhs_at, variant: str, make_wide_stage=None, small_lanes=True):
    """The substep loop for one plant, over ``rhs_at(work, src, i)`` → the 8 derivatives at lane
    ``i`` of the state stored from row ``src``. Every stage is its own lane loop with constant
    rows (no branch inside), which is what lets LLVM vectorise it. ``variant`` names its
    closures (:func:`_compiled_closure`)."""

    def make_lane_stage(src, final):
        key = (rhs_at, src, final)  # one per plant RHS, shared by the integrators that use it
        if key in _LANE_STAGES:
            return _LANE_STAGES[key]

        def stage(work, lanes, keep, weight, step):
            # not final: K = keep·K + weight·d, T = X + step·d;  final: X = X + step·(K + d)
            # (the min() bounds the trip count by LANES: LLVM then proves the rows disjoint)
            for i in range(min(lanes, LANES)):
                _rk_update(work, i, rhs_at(work, src, i), final, keep, weight, step)

        plant = rhs_at.py_func.__name__.strip("_")
        _LANE_STAGES[key] = _compiled_closure(stage, f"{plant}_{src}_{int(final)}")
        return _LANE_STAGES[key]

    def make_stage(src, final):
        lane_stage = make_lane_stage(src, final)
        if make_wide_stage is None:
            return lane_stage
        wide_stage = make_wide_stage(src, final)
        if not small_lanes:
            return wide_stage

        def stage(work, lanes, keep, weight, step):
            if lanes >= WIDE_LANES:
                wide_stage(work, lanes, keep, weight, step)
            else:
                lane_stage(work, lanes, keep, weight, step)

        return _compiled_closure(stage, f"{variant}_{src}_{int(final)}")

    from_state, from_stage = make_stage(_X, False), make_stage(_T, False)
    final_from_stage, final_from_state = make_stage(_T, True), make_stage(_X, True)

    def integrate(work, lanes, dt, substeps, rk4):
        for _ in range(substeps):
            _torques(work, lanes, dt)
            if rk4:
                from_state(work, lanes, 0.0, 1.0, 0.5 * dt)
                from_stage(work, lanes, 1.0, 2.0, 0.5 * dt)
                from_stage(work, lanes, 1.0, 2.0, dt)
                final_from_stage(work, lanes, 0.0, 0.0, dt / 6.0)
            else:  # explicit Euler, K kept at zero: X = X + dt·f(X)
                final_from_state(work, lanes, 0.0, 0.0, dt)

    return _compiled_closure(integrate, variant)


@njit(cache=True, inline="always")
def _slip_at(work, src, i):
    p = _P
    return slip_rhs_compiled(
        work[_at(src + 2, i)], work[_at(src + 3, i)], work[_at(src + 4, i)],
        work[_at(src + 5, i)], work[_at(src + 6, i)], work[_at(src + 7, i)],
        work[_at(_TAU1, i)], work[_at(_TAU2, i)],
        work[_at(p + MASS, i)], work[_at(p + INERTIA, i)], work[_at(p + WHEEL_INERTIA, i)],
        work[_at(p + WHEEL_RADIUS, i)], work[_at(p + HALF_AXLE, i)], work[_at(p + COM_OFFSET, i)],
        work[_at(p + STIFFNESS, i)], work[_at(p + SHAPE, i)], work[_at(p + CURVATURE, i)],
        work[_at(p + VELOCITY_EPSILON, i)], work[_at(_MU, i)],
    )  # fmt: skip


@njit(cache=True, inline="always")
def _rigid_at(work, src, i):
    p = _P
    x_dot, y_dot, phi_dot, w1_dot, w2_dot = rigid_rhs_compiled(
        work[_at(src + 2, i)], work[_at(src + 6, i)], work[_at(src + 7, i)],
        work[_at(_TAU1, i)], work[_at(_TAU2, i)],
        work[_at(p + MASS, i)], work[_at(p + INERTIA, i)], work[_at(p + WHEEL_INERTIA, i)],
        work[_at(p + WHEEL_RADIUS, i)], work[_at(p + HALF_AXLE, i)], work[_at(p + COM_OFFSET, i)],
    )  # fmt: skip
    return x_dot, y_dot, phi_dot, 0.0, 0.0, 0.0, w1_dot, w2_dot


def _make_slip_phases(atan, sin, sincos):
    """The phases of the slip RHS at one lane, over the given atan, sin and sincos (fast_math's
    exact ones, or the approximate ones of SimParams.fast_rhs)."""

    @njit(cache=True, inline="always")
    def inputs(work, src, i):
        """sin φ, cos φ and the three arguments B·S of the magic formula (the slip angle's
        still as the ratio whose atan it is) of lane ``i`` into the scratch rows."""
        sin_phi, cos_phi = sincos(work[_at(src + 2, i)])
        vx, vy, phi_dot = work[_at(src + 3, i)], work[_at(src + 4, i)], work[_at(src + 5, i)]
        radius, half_axle = work[_at(_P + WHEEL_RADIUS, i)], work[_at(_P + HALF_AXLE, i)]
        v_eps, stiffness = work[_at(_P + VELOCITY_EPSILON, i)], work[_at(_P + STIFFNESS, i)]
        v0 = vx * cos_phi + vy * sin_phi
        v1 = v0 + half_axle * phi_dot
        v2 = v0 - half_axle * phi_dot
        lateral = -vx * sin_phi + vy * cos_phi - work[_at(_P + COM_OFFSET, i)] * phi_dot
        slip1 = (radius * work[_at(src + 6, i)] - v1) / np.maximum(np.abs(v1), v_eps)
        slip2 = (radius * work[_at(src + 7, i)] - v2) / np.maximum(np.abs(v2), v_eps)
        work[_at(_SIN, i)], work[_at(_COS, i)] = sin_phi, cos_phi
        work[_at(_Q, i)] = stiffness * slip1
        work[_at(_Q + 1, i)] = stiffness * slip2
        work[_at(_Q + 2, i)] = lateral / np.maximum(np.abs(v0), v_eps)

    @njit(cache=True, inline="always")
    def slip_angle(work, i):
        work[_at(_Q + 2, i)] = work[_at(_P + STIFFNESS, i)] * atan(work[_at(_Q + 2, i)])

    @njit(cache=True, inline="always")
    def magic_phi(work, f, i):
        """Φ = BS + E (atan BS − BS) of force ``f``."""
        bs = work[_at(_Q + f, i)]
        work[_at(_Q + f, i)] = bs + work[_at(_P + CURVATURE, i)] * (atan(bs) - bs)

    @njit(cache=True, inline="always")
    def magic_atan(work, f, i):
        work[_at(_Q + f, i)] = atan(work[_at(_Q + f, i)])

    @njit(cache=True, inline="always")
    def magic_sin(work, f, i):
        work[_at(_Q + f, i)] = sin(work[_at(_P + SHAPE, i)] * work[_at(_Q + f, i)])

    return inputs, slip_angle, magic_phi, magic_atan, magic_sin


_SLIP_PHASES = _make_slip_phases(fast_atan, fast_sin_wide, fast_sincos_wide)
_FAST_SLIP_PHASES = _make_slip_phases(approx_atan, approx_sin, approx_sincos)


@njit(cache=True, inline="always")
def _slip_update(work, src, i, final, keep, weight, step):
    """The derivatives of lane ``i`` from the scratch rows, and the RK update with them."""
    mass, offset = work[_at(_P + MASS, i)], work[_at(_P + COM_OFFSET, i)]
    radius, half_axle = work[_at(_P + WHEEL_RADIUS, i)], work[_at(_P + HALF_AXLE, i)]
    wheel_inertia, inertia = work[_at(_P + WHEEL_INERTIA, i)], work[_at(_P + INERTIA, i)]
    r_mass, r_inertia, r_wheel = (
        work[_at(_R_MASS, i)],
        work[_at(_R_INERTIA, i)],
        work[_at(_R_WHEEL, i)],
    )
    sin_phi, cos_phi = work[_at(_SIN, i)], work[_at(_COS, i)]
    wheel_peak = work[_at(_MU, i)] * mass * GRAVITY * 0.5
    force1 = wheel_peak * work[_at(_Q, i)]
    force2 = wheel_peak * work[_at(_Q + 1, i)]
    force3 = -(2.0 * wheel_peak * work[_at(_Q + 2, i)])
    longitudinal = force1 + force2
    d = (
        work[_at(src + 3, i)],
        work[_at(src + 4, i)],
        work[_at(src + 5, i)],
        divide(longitudinal * cos_phi - force3 * sin_phi, mass, r_mass),
        divide(longitudinal * sin_phi + force3 * cos_phi, mass, r_mass),
        divide((force1 - force2) * half_axle - force3 * offset, inertia, r_inertia),
        divide(work[_at(_TAU1, i)] - radius * force1, wheel_inertia, r_wheel),
        divide(work[_at(_TAU2, i)] - radius * force2, wheel_inertia, r_wheel),
    )
    _rk_update(work, i, d, final, keep, weight, step)


def _make_slip_integrator():
    """The slip plant's substep loop. Its RHS is evaluated in phases, each one lane loop over
    every lane of the chunk with its intermediate results in scratch rows: sincos φ and the
    slip ratios; the slip angle's atan; then per force Φ = BS + E (atan BS − BS), atan Φ and
    sin(C atan Φ); the derivatives with the RK update. One loop holding the whole RHS (~800
    instructions for 4 lanes) is one long chain of dependent divisions and polynomials per
    iteration, longer than the out-of-order window, so the core waited on latencies; short
    loops overlap their iterations. Every lane computes the same operations in the same
    order as slip_rhs_compiled (FMAs only where fast_math writes them): the same bits.

    Below WIDE_LANES active lanes the one-loop stage of _make_integrator runs instead (with
    256-bit vectors over lanes rounded to SIMD_ROUND): the phased loops ran slower there."""

    def make_stage(src, final, phases, variant):
        inputs, slip_angle, magic_phi, magic_atan, magic_sin = phases

        def stage(work, lanes, keep, weight, step):
            _prefer_512_bit()
            n = min(lanes, LANES)
            for i in range(n):
                inputs(work, src, i)
            for i in range(n):
                slip_angle(work, i)
            for f in range(3):
                for i in range(n):
                    magic_phi(work, f, i)
            for f in range(3):
                for i in range(n):
                    magic_atan(work, f, i)
            for f in range(3):
                for i in range(n):
                    magic_sin(work, f, i)
            for i in range(n):
                _slip_update(work, src, i, final, keep, weight, step)

        return _compiled_closure(stage, f"{variant}_{src}_{int(final)}")

    exact = _make_integrator(
        _slip_at, "slip", lambda src, final: make_stage(src, final, _SLIP_PHASES, "slip")
    )
    fast = _make_integrator(
        _slip_at,
        "slip_fast",
        lambda src, final: make_stage(src, final, _FAST_SLIP_PHASES, "slip_fast"),
        small_lanes=False,
    )
    return exact, fast


_integrate_slip, _integrate_slip_fast = _make_slip_integrator()
_integrate_slip_small = _make_integrator(_slip_at, "slip_small")
"""The one-loop stage alone: what _integrate_slip runs below WIDE_LANES active lanes."""
_integrate_rigid = _make_integrator(_rigid_at, "rigid")


@njit(cache=True, inline="always")
def _state_row(plant, field):
    """Work-buffer row of state field ``field`` (rigid fields 3, 4 → rows 6, 7)."""
    return field + 3 if plant == RIGID and field >= 3 else field


FAST = False
"""True in the copies of the functions below that make the fast_rhs kernel (_kernel_copy)."""


def _advance_chunk(plant, first, count, state, actions, modes, integrals, torque, params, mu,
                   dt, substeps, rk4):  # fmt: skip
    """Lanes ``first .. first+count`` (robots flattened over the batch) through one control step."""
    robots = state.shape[1]
    size = 8 if plant == SLIP else 5
    lanes = min(LANES, (count + SIMD_ROUND - 1) // SIMD_ROUND * SIMD_ROUND)
    if lanes >= WIDE_LANES or FAST:
        lanes = min(LANES, (count + WIDE_ROUND - 1) // WIDE_ROUND * WIDE_ROUND)
    work = np.zeros(_ROWS * LANES)
    for i in range(lanes):
        g = first + min(i, count - 1)  # padding lanes repeat the last robot (always finite)
        b, r = g // robots, g % robots
        for f in range(size):
            work[_at(_X + _state_row(plant, f), i)] = state[b, r, f]
        work[_at(_I1, i)], work[_at(_I2, i)] = integrals[b, r, 0], integrals[b, r, 1]
        work[_at(_A0, i)], work[_at(_A1, i)] = actions[b, r, 0], actions[b, r, 1]
        work[_at(_MODE, i)] = modes[r]
        work[_at(_MU, i)] = mu[b, r]
        for k in range(NUM_PARAMS):
            work[_at(_P + k, i)] = params[b, r, k]
        work[_at(_R_MASS, i)] = 1.0 / params[b, r, MASS]
        work[_at(_R_INERTIA, i)] = 1.0 / params[b, r, INERTIA]
        work[_at(_R_WHEEL, i)] = 1.0 / params[b, r, WHEEL_INERTIA]
    if plant == SLIP:
        _integrate_slip(work, lanes, dt, substeps, rk4)
    else:
        _integrate_rigid(work, lanes, dt, substeps, rk4)
    for i in range(count):
        g = first + i
        b, r = g // robots, g % robots
        for f in range(size):
            state[b, r, f] = work[_at(_X + _state_row(plant, f), i)]
        integrals[b, r, 0], integrals[b, r, 1] = work[_at(_I1, i)], work[_at(_I2, i)]
        torque[b, r, 0] = work[_at(_SUM1, i)] / substeps
        torque[b, r, 1] = work[_at(_SUM2, i)] / substeps


@njit(cache=True, inline="always")
def _advance_kinematic(state, actions, params, b, r, dt):
    p = params[b, r]
    v = _clip(actions[b, r, 0], p[SPEED_MAX])
    omega = _clip(actions[b, r, 1], p[TURN_RATE_MAX])
    st = state[b, r]
    st[0], st[1], st[2] = exact_step_compiled(st[0], st[1], st[2], v, omega, dt)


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


def _integrate_all(plant, state, actions, modes, integrals, applied_torque, params, mu, dt,
                   substeps, rk4):  # fmt: skip
    """Every robot through one control step: exact arcs (kinematic) or chunks of lanes."""
    batch, robots = state.shape[0], state.shape[1]
    total = batch * robots
    if plant == KINEMATIC:
        for g in prange(total):
            _advance_kinematic(state, actions, params, g // robots, g % robots, dt * substeps)
        return
    chunks = (total + LANES - 1) // LANES
    for c in prange(chunks):
        first = c * LANES
        _advance_chunk(
            plant, first, min(LANES, total - first), state, actions, modes, integrals,
            applied_torque, params, mu, dt, substeps, rk4,
        )  # fmt: skip


def _undo_unhealthy(plant, state, integrals, start_state, start_integrals, limit_position,
                    limit_speed, diverged):  # fmt: skip
    """Formations frozen or newly non-finite/absurd go back to the start of the step, flagged."""
    for b in prange(state.shape[0]):
        healthy = not diverged[b]
        for r in range(state.shape[1]):
            healthy = healthy and _healthy(plant, state[b, r], limit_position, limit_speed)
        if not healthy:
            state[b] = start_state[b]
            integrals[b] = start_integrals[b]
            diverged[b] = True


def _named_copy(function, suffix: str, **names):
    """The same Python function under another name (and with the global ``names`` replaced).
    numba's on-disk cache is keyed by the function's qualified name, line and code, NOT by its
    compile options: compiled serially and in parallel from one function, the two variants
    share one cache entry and whichever is compiled first is loaded for both (the parallel
    kernel then ran serially, at half the speed on two cores). Distinct names give distinct
    entries."""
    copy = types.FunctionType(
        function.__code__, {**function.__globals__, **names}, function.__name__ + suffix,
        function.__defaults__, function.__closure__,
    )  # fmt: skip
    copy.__qualname__ = function.__qualname__ + suffix
    return copy


# The fast_rhs kernel is a copy of the whole call chain with the fast slip integrator in it,
# so that the default kernel does not compile (or even contain) the approximate variants.
_advance_exact = njit(cache=True, error_model="numpy")(_named_copy(_advance_chunk, "_exact"))
_advance_fast = njit(cache=True, error_model="numpy")(
    _named_copy(_advance_chunk, "_fast", FAST=True, _integrate_slip=_integrate_slip_fast)
)
_integrate_serial = njit(cache=True, error_model="numpy")(
    _named_copy(_integrate_all, "_serial", _advance_chunk=_advance_exact)
)
_integrate_parallel = njit(cache=True, error_model="numpy", parallel=True)(
    _named_copy(_integrate_all, "_parallel", _advance_chunk=_advance_exact)
)
# Batches of fewer than WIDE_LANES robots never reach the phased stages: their own copy of the
# serial chain without them, so that a command that only steps small batches (a paper's
# reproduction, the PettingZoo face) does not compile them (about 10 s of a first run).
_advance_small = njit(cache=True, error_model="numpy")(
    _named_copy(_advance_chunk, "_small", _integrate_slip=_integrate_slip_small)
)
_integrate_small = njit(cache=True, error_model="numpy")(
    _named_copy(_integrate_all, "_small", _advance_chunk=_advance_small)
)
_integrate_fast_serial = njit(cache=True, error_model="numpy")(
    _named_copy(_integrate_all, "_fast_serial", _advance_chunk=_advance_fast)
)
_integrate_fast_parallel = njit(cache=True, error_model="numpy", parallel=True)(
    _named_copy(_integrate_all, "_fast_parallel", _advance_chunk=_advance_fast)
)
_undo_serial = njit(cache=True, error_model="numpy")(_named_copy(_undo_unhealthy, "_serial"))
_undo_parallel = njit(cache=True, error_model="numpy", parallel=True)(
    _named_copy(_undo_unhealthy, "_parallel")
)


@njit(cache=True, error_model="numpy")
def control_step_serial(
    plant, state, actions, modes, integrals, applied_torque, params, mu, dt, substeps, rk4,
    limit_position, limit_speed, diverged,
):  # fmt: skip
    """One control step for the whole batch, in place. A formation whose state turns
    non-finite or absurd is restored to its state at the start of the step and flagged in
    ``diverged``; flagged formations are frozen (not integrated) until reset. ``dt`` is the
    physics substep (the whole control step for the kinematic plant, ``substeps`` = 1)."""
    start_state, start_integrals = state.copy(), integrals.copy()
    _integrate_serial(plant, state, actions, modes, integrals, applied_torque, params, mu, dt,
                      substeps, rk4)  # fmt: skip
    _undo_serial(plant, state, integrals, start_state, start_integrals, limit_position,
                 limit_speed, diverged)  # fmt: skip


@njit(cache=True, error_model="numpy")
def control_step_parallel(
    plant, state, actions, modes, integrals, applied_torque, params, mu, dt, substeps, rk4,
    limit_position, limit_speed, diverged,
):  # fmt: skip
    """:func:`control_step_serial` with the robots' chunks in parallel threads (the parallel
    loops live in their own functions: a prange inside a branch of this one was lowered
    serially)."""
    start_state, start_integrals = state.copy(), integrals.copy()
    _integrate_parallel(plant, state, actions, modes, integrals, applied_torque, params, mu,
                        dt, substeps, rk4)  # fmt: skip
    _undo_parallel(plant, state, integrals, start_state, start_integrals, limit_position,
                   limit_speed, diverged)  # fmt: skip


control_step_small = njit(cache=True, error_model="numpy")(
    _named_copy(control_step_serial.py_func, "_small", _integrate_serial=_integrate_small)
)
"""control_step_serial for batches of fewer than WIDE_LANES robots: the same bits, without
the phased stages compiled in."""
control_step_fast_serial = njit(cache=True, error_model="numpy")(
    _named_copy(control_step_serial.py_func, "_fast", _integrate_serial=_integrate_fast_serial)
)
"""control_step_serial with the approximate slip RHS (SimParams.fast_rhs)."""
control_step_fast_parallel = njit(cache=True, error_model="numpy")(
    _named_copy(
        control_step_parallel.py_func, "_fast", _integrate_parallel=_integrate_fast_parallel
    )
)
"""control_step_parallel with the approximate slip RHS (SimParams.fast_rhs)."""
