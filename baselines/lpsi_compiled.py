"""The l-ψ laws ``lpsi_kinematic`` and ``lpsi_io`` compiled: per formation and follower in
scalar code on the view's measurement buffers (``motion`` (B, R, channels), ``errors`` (B, F,
3)), with the formulas of :mod:`baselines.lpsi`, :mod:`baselines.relative`,
:mod:`baselines.models` and :mod:`formation_env.geometry` written out (docs/controllers.md).
The numpy form of each law is kept as the reference in tests/test_lpsi_compiled.py (agreement
to 1e-12); numpy's per-call overhead on (B, F, 2) arrays made these laws cost 60–150 µs a step
at batch 1, more than the physics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from baselines.slip_model_compiled import slip_terms
from formation_env.geometry_compiled import lpsi_drift, wrap
from formation_env.measure import (
    BEARING,
    DISTANCE,
    FORWARD_SPEED,
    HEADING,
    LOOK_AHEAD,
    LOOK_AHEAD_ACCELERATION,
    LOOK_AHEAD_VELOCITY,
    MU,
    RELATIVE_HEADING,
    TURN_ACCELERATION,
    TURN_RATE,
    VELOCITY,
    WHEEL_SPEEDS,
)


@njit(cache=True)
def kinematic_commands(motion, errors, parents, desired_distance, desired_bearing, offset,
                       distance_gain, bearing_gain):  # fmt: skip
    """(B, F, 2) unicycle commands (v, ω) = G⁻¹(ν − F), ν = −a ⊙ e: G⁻¹ = [[cos γ, −l sin γ],
    [sin γ / L, l cos γ / L]], F = (−v_K cos ψ − L ω_K sin ψ, (v_K sin ψ − L ω_K cos ψ)/l −
    ω_K) from the direct leader K's broadcast (v_K, ω_K)."""
    batch, followers = errors.shape[0], errors.shape[1]
    out = np.empty((batch, followers, 2))
    for b in range(batch):
        for f in range(followers):
            k = parents[f + 1]
            l, psi = errors[b, f, DISTANCE], errors[b, f, BEARING]
            gamma = errors[b, f, RELATIVE_HEADING]
            v_k, w_k = motion[b, k, FORWARD_SPEED], motion[b, k, TURN_RATE]
            drift_l, drift_psi = lpsi_drift(l, psi, v_k, w_k, offset)
            nu_l = -distance_gain * (l - desired_distance[f]) - drift_l
            nu_psi = -bearing_gain * wrap(psi - desired_bearing[f]) - drift_psi
            cos_g, sin_g = math.cos(gamma), math.sin(gamma)
            out[b, f, 0] = cos_g * nu_l - l * sin_g * nu_psi
            out[b, f, 1] = sin_g / offset * nu_l + l * cos_g / offset * nu_psi
    return out


@njit(cache=True)
def io_torques(motion, errors, parents, desired_distance, desired_bearing, model, stiffness,
               damping, min_distance):  # fmt: skip
    """(B, F, 2) wheel torques of the slip-unaware second-order law z̈ = −k_v ż − k_p e on the
    no-slip model, ``model`` = (M, I, Iw, r, b, d, L, τ_max). With ρ = P_F − P_K (look-ahead
    points), l = max(|ρ|, l_min), J = [ρᵀ/l; ρ⊥ᵀ/l²]:
    z̈ = J (P̈_F(τ) − P̈_K) + ((|ρ̇|² − l̇²)/l, −2 l̇ β̇ / l − φ̈_K), P̈_F(τ) = Γ (A τ + a) + c with
    Γ = [u, L' n], (v̇0, φ̈) = A τ + a and c = v0 φ̇ n − L' φ̇² u (L' = L + d); τ solves the 2×2
    system, NaN → 0, clipped to ±τ_max."""
    mass, inertia, wheel_inertia, radius, half_axle, com, look_ahead, torque_max = model
    arm = look_ahead + com
    body_mass = mass + 2.0 * wheel_inertia / radius**2
    body_inertia = inertia + mass * com**2 + 2.0 * wheel_inertia * half_axle**2 / radius**2
    gv, gw = 1.0 / (radius * body_mass), half_axle / (radius * body_inertia)  # A's rows
    batch, followers = errors.shape[0], errors.shape[1]
    out = np.empty((batch, followers, 2))
    for b in range(batch):
        for f in range(followers):
            me, k = f + 1, parents[f + 1]
            rx = motion[b, me, LOOK_AHEAD] - motion[b, k, LOOK_AHEAD]
            ry = motion[b, me, LOOK_AHEAD + 1] - motion[b, k, LOOK_AHEAD + 1]
            vx = motion[b, me, LOOK_AHEAD_VELOCITY] - motion[b, k, LOOK_AHEAD_VELOCITY]
            vy = motion[b, me, LOOK_AHEAD_VELOCITY + 1] - motion[b, k, LOOK_AHEAD_VELOCITY + 1]
            l = max(math.sqrt(rx * rx + ry * ry), min_distance)
            l_dot = (rx * vx + ry * vy) / l
            beta_dot = (rx * vy - ry * vx) / l**2
            j00, j01, j10, j11 = rx / l, ry / l, -ry / l**2, rx / l**2
            # the no-slip model of the follower: P̈_F = gain τ + drift
            phi, v0 = motion[b, me, HEADING], motion[b, me, FORWARD_SPEED]
            w = motion[b, me, TURN_RATE]
            ux, uy = math.cos(phi), math.sin(phi)
            nx, ny = -uy, ux
            g00, g01, g10, g11 = ux, arm * nx, uy, arm * ny  # Γ = [u, L' n]
            a_v, a_w = mass * com * w * w / body_mass, -mass * com * v0 * w / body_inertia
            k00, k01 = g00 * gv + g01 * gw, g00 * gv - g01 * gw  # Γ A
            k10, k11 = g10 * gv + g11 * gw, g10 * gv - g11 * gw
            drift_x = g00 * a_v + g01 * a_w + v0 * w * nx - arm * w * w * ux
            drift_y = g10 * a_v + g11 * a_w + v0 * w * ny - arm * w * w * uy
            # the wanted output acceleration and what does not depend on τ
            z_l, z_b = l_dot, beta_dot - motion[b, k, TURN_RATE]
            e_l = errors[b, f, DISTANCE] - desired_distance[f]
            e_b = wrap(errors[b, f, BEARING] - desired_bearing[f])
            nu_l, nu_b = -damping * z_l - stiffness * e_l, -damping * z_b - stiffness * e_b
            dx = drift_x - motion[b, k, LOOK_AHEAD_ACCELERATION]
            dy = drift_y - motion[b, k, LOOK_AHEAD_ACCELERATION + 1]
            free_l = (vx * vx + vy * vy - l_dot**2) / l + j00 * dx + j01 * dy
            free_b = -2.0 * l_dot * beta_dot / l - motion[b, k, TURN_ACCELERATION]
            free_b += j10 * dx + j11 * dy
            d00, d01 = j00 * k00 + j01 * k10, j00 * k01 + j01 * k11  # J Γ A
            d10, d11 = j10 * k00 + j11 * k10, j10 * k01 + j11 * k11
            r_l, r_b = nu_l - free_l, nu_b - free_b
            det = d00 * d11 - d01 * d10
            for i, value in enumerate(((d11 * r_l - d01 * r_b) / det,
                                       (d00 * r_b - d10 * r_l) / det)):  # fmt: skip
                if math.isnan(value):
                    value = 0.0
                out[b, f, i] = min(max(value, -torque_max), torque_max)
    return out


@njit(cache=True, inline="always")
def _filtered(robot, previous_acc, previous_turn, alpha):
    """A robot's broadcast (look-ahead acceleration x, y, turn acceleration) through the
    first-order low-pass x_f ← x_f + α (x − x_f); exactly the broadcast when α = 1."""
    ax = robot[LOOK_AHEAD_ACCELERATION]
    ay = robot[LOOK_AHEAD_ACCELERATION + 1]
    turn = robot[TURN_ACCELERATION]
    if alpha == 1.0:
        return ax, ay, turn
    return (previous_acc[0] + alpha * (ax - previous_acc[0]),
            previous_acc[1] + alpha * (ay - previous_acc[1]),
            previous_turn + alpha * (turn - previous_turn))  # fmt: skip


@njit(cache=True)
def slip_torques(motion, errors, parents, desired_distance, desired_bearing, model, traction,
                 gains, traction_damping, min_distance, control_dt, previous_acc,
                 previous_turn, switching, sliding, jerk_alpha):  # fmt: skip
    """(B, F, 2) wheel torques of the slip-sensitive third-order law z⃛ = −k_i z̈ − k_v ż − k_p e
    on the slip model (``gains`` = (k_p, k_v, k_i)): P⃛_F = Q diag(g) τ + drift
    (:func:`baselines.slip_model_compiled.slip_terms`), the direct leader's jerk differenced
    from the previous broadcast (``previous_acc`` (B, R, 2), ``previous_turn`` (B, R), updated
    in place to this step's) through a first-order low-pass of gain ``jerk_alpha`` = T/(T_f + T)
    (the broadcast filtered, then differenced: 1 differences the raw broadcast), Ḟ from the
    2×2 system J Q Ḟ = ν − free, τ_i = Ḟ_i g_i/(g_i² + λ_i²) with λ = damping × g(0),
    NaN → 0, clipped to ±τ_max.

    ``switching`` = (K_l, K_ψ, φ_l, φ_ψ): the integral sliding-mode outer loop
    (docs/sliding_mode.md) adds −K sat(σ/φ) to ν, σ = z̈ + k_i ż + k_v e + k_p ∫e dt (z̈ from the
    measured accelerations) minus its
    value at the first step, with ``sliding`` (B, F, 5) its state (∫e, the two offsets, a
    started flag), updated in place; K = 0 switches it off (the plain law). Where a torque
    saturates, σ restarts from zero at the next step (anti-windup)."""
    kp, kv, ki = gains[0], gains[1], gains[2]
    torque_max = model[7]
    batch, followers = errors.shape[0], errors.shape[1]
    out = np.empty((batch, followers, 2))
    for b in range(batch):
        for f in range(followers):
            me, k = f + 1, parents[f + 1]
            m = motion[b, me]
            terms = slip_terms(
                m[HEADING], m[VELOCITY], m[VELOCITY + 1], m[TURN_RATE], m[WHEEL_SPEEDS],
                m[WHEEL_SPEEDS + 1], m[MU], model, traction,
            )  # fmt: skip
            acc_x, acc_y, drift_x, drift_y, q1x, q1y, q2x, q2y, g1, g2, z1, z2 = terms[:12]
            rx = m[LOOK_AHEAD] - motion[b, k, LOOK_AHEAD]
            ry = m[LOOK_AHEAD + 1] - motion[b, k, LOOK_AHEAD + 1]
            vx = m[LOOK_AHEAD_VELOCITY] - motion[b, k, LOOK_AHEAD_VELOCITY]
            vy = m[LOOK_AHEAD_VELOCITY + 1] - motion[b, k, LOOK_AHEAD_VELOCITY + 1]
            l = max(math.sqrt(rx * rx + ry * ry), min_distance)
            l_dot = (rx * vx + ry * vy) / l
            beta_dot = (rx * vy - ry * vx) / l**2
            j00, j01, j10, j11 = rx / l, ry / l, -ry / l**2, rx / l**2
            # the leader's broadcast accelerations, low-passed (exactly the raw ones when
            # jerk_alpha is 1), and their jerk as the difference of the filtered broadcast
            lead_ax, lead_ay, lead_turn = _filtered(motion[b, k], previous_acc[b, k],
                                                    previous_turn[b, k], jerk_alpha)  # fmt: skip
            jerk_x = (lead_ax - previous_acc[b, k, 0]) / control_dt
            jerk_y = (lead_ay - previous_acc[b, k, 1]) / control_dt
            turn_jerk = (lead_turn - previous_turn[b, k]) / control_dt
            ax = acc_x - lead_ax  # ρ̈
            ay = acc_y - lead_ay
            l_ddot = j00 * ax + j01 * ay + (vx * vx + vy * vy - l_dot**2) / l
            beta_ddot = j10 * ax + j11 * ay + (-2 * l_dot * beta_dot / l)
            z_dot_l, z_dot_b = l_dot, beta_dot - motion[b, k, TURN_RATE]
            z_ddot_l, z_ddot_b = l_ddot, beta_ddot - lead_turn
            e_l = errors[b, f, DISTANCE] - desired_distance[f]
            e_b = wrap(errors[b, f, BEARING] - desired_bearing[f])
            nu_l = -ki * z_ddot_l - kv * z_dot_l - kp * e_l
            nu_b = -ki * z_ddot_b - kv * z_dot_b - kp * e_b
            raw_l = raw_b = 0.0
            if switching[0] > 0.0 or switching[1] > 0.0:
                st = sliding[b, f]
                # z̈ from the MEASURED accelerations (the IMU), not the model's prediction, so
                # that σ sees the model's error too
                mx = m[LOOK_AHEAD_ACCELERATION] - lead_ax
                my = m[LOOK_AHEAD_ACCELERATION + 1] - lead_ay
                seen_l = j00 * mx + j01 * my + (vx * vx + vy * vy - l_dot**2) / l
                seen_b = j10 * mx + j11 * my - 2 * l_dot * beta_dot / l
                seen_b -= lead_turn
                raw_l = seen_l + ki * z_dot_l + kv * e_l + kp * st[0]
                raw_b = seen_b + ki * z_dot_b + kv * e_b + kp * st[1]
                if st[4] == 0.0:  # σ(0) = 0: no reaching phase
                    st[2], st[3], st[4] = raw_l, raw_b, 1.0
                nu_l -= switching[0] * min(max((raw_l - st[2]) / switching[2], -1.0), 1.0)
                nu_b -= switching[1] * min(max((raw_b - st[3]) / switching[3], -1.0), 1.0)
                st[0] += e_l * control_dt
                st[1] += e_b * control_dt
            free_l = (3 * (vx * ax + vy * ay) - 3 * l_dot * l_ddot) / l
            free_b = ((vx * ay - vy * ax) - 2 * (l_dot**2 + l * l_ddot) * beta_dot
                      - 4 * l * l_dot * beta_ddot) / l**2  # fmt: skip
            free_b -= turn_jerk
            dx, dy = drift_x - jerk_x, drift_y - jerk_y
            free_l += j00 * dx + j01 * dy
            free_b += j10 * dx + j11 * dy
            d00, d01 = j00 * q1x + j01 * q1y, j00 * q2x + j01 * q2y  # J Q
            d10, d11 = j10 * q1x + j11 * q1y, j10 * q2x + j11 * q2y
            r_l, r_b = nu_l - free_l, nu_b - free_b
            det = d00 * d11 - d01 * d10
            rates = ((d11 * r_l - d01 * r_b) / det, (d00 * r_b - d10 * r_l) / det)
            gain, zero = (g1, g2), (z1, z2)
            saturated = False
            for i in range(2):
                lam = traction_damping * zero[i]
                value = rates[i] * gain[i] / (gain[i] ** 2 + lam**2)
                if math.isnan(value):
                    value = 0.0
                saturated = saturated or abs(value) > torque_max
                out[b, f, i] = min(max(value, -torque_max), torque_max)
            if saturated and (switching[0] > 0.0 or switching[1] > 0.0):
                # anti-windup: the torques could not follow ν, so σ restarts from zero here
                sliding[b, f, 2] += raw_l - sliding[b, f, 2] + kp * e_l * control_dt
                sliding[b, f, 3] += raw_b - sliding[b, f, 3] + kp * e_b * control_dt
        for r in range(motion.shape[1]):
            filtered = _filtered(motion[b, r], previous_acc[b, r], previous_turn[b, r], jerk_alpha)
            previous_acc[b, r, 0], previous_acc[b, r, 1], previous_turn[b, r] = filtered
    return out
