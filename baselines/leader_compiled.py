"""The slip-sensitive leader law ``leader_slip`` (baselines/leader.py) compiled: per formation in
scalar code on the view's ``motion`` buffer (B, R, channels), with the path frame of
``paths/frame.py`` and the slip model's jerk terms of :mod:`baselines.slip_model_compiled`
(docs/controllers.md, "Leader: dynamic path following"). The numpy form of the law is kept as
the reference in tests/numpy_laws.py (agreement to 1e-12, tests/test_leader_law.py); numpy's
per-call overhead on (B, 2) arrays made it cost ~210 µs a step at batch 1, eight times the
physics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from baselines.slip_model_compiled import slip_terms
from formation_env.measure import (
    FORWARD_SPEED,
    HEADING,
    LOOK_AHEAD_VELOCITY,
    MU,
    TURN_RATE,
    VELOCITY,
    WHEEL_SPEEDS,
)


@njit(cache=True)
def slip_torques(motion, lateral, path_heading, curvature, desired_speed, model, traction,
                 gains, speed_gains, traction_damping, min_alignment):  # fmt: skip
    """(B, 2) leader wheel torques of h⃛1 = −k_i ḧ1 − k_v ḣ1 − k_p h1 and ḧ2 = −k_1 ḣ2 −
    k_0 (h2 − v_d) on the slip model (``gains`` = (k_p, k_v, k_i), ``speed_gains`` = (k_0,
    k_1), ``model`` = (M, I, Iw, r, b, d, L, τ_max), ``traction`` = (B, C, E, v_eps)), from the
    path frame (h1 = ``lateral``, θ_path, κ) at the leader's look-ahead point P. With t̂, n̂
    the path's tangent and normal, a = t̂·Ṗ, ṡ = a/(1 − κ h1), P̈ and P⃛ = Q diag(g) τ + drift of
    the slip model (:func:`baselines.slip_model_compiled.slip_terms`):
    ḧ1 = n̂·P̈ − κ a ṡ, ȧ = t̂·P̈ + κ ṡ ḣ1,
    h⃛1 = n̂·P⃛ − κ ṡ t̂·P̈ − κ [2 a ȧ/(1 − κ h1) + a² κ ḣ1/(1 − κ h1)²];
    the decoupling rows on (Ḟ1, Ḟ2) are n̂ᵀQ (its n̂·n = cos(φ − θ_path) floored at
    ``min_alignment``) and (1/M, 1/M); τ_i = Ḟ_i g_i/(g_i² + λ_i²), λ = damping × g(0), NaN → 0,
    clipped to ±τ_max."""
    kp, kv, ki = gains[0], gains[1], gains[2]
    k0, k1 = speed_gains[0], speed_gains[1]
    mass, inertia, half_axle, look_ahead = model[0], model[1], model[4], model[6]
    torque_max = model[7]
    turning = look_ahead * half_axle / inertia
    out = np.empty((lateral.size, 2))
    for b in range(lateral.size):
        m = motion[b, 0]
        phi = m[HEADING]
        terms = slip_terms(
            phi, m[VELOCITY], m[VELOCITY + 1], m[TURN_RATE], m[WHEEL_SPEEDS],
            m[WHEEL_SPEEDS + 1], m[MU], model, traction,
        )  # fmt: skip
        acc_x, acc_y, drift_x, drift_y = terms[0], terms[1], terms[2], terms[3]
        gain, zero = (terms[8], terms[9]), (terms[10], terms[11])
        v0_dot, speed_drift = terms[12], terms[13]
        tx, ty = math.cos(path_heading[b]), math.sin(path_heading[b])  # t̂; n̂ = (−ty, tx)
        px, py = m[LOOK_AHEAD_VELOCITY], m[LOOK_AHEAD_VELOCITY + 1]
        h1, kappa = lateral[b], curvature[b]
        along = tx * px + ty * py
        h1_dot = -ty * px + tx * py
        shrink = 1.0 - kappa * h1
        arc_rate = along / shrink
        normal_acc, tangent_acc = -ty * acc_x + tx * acc_y, tx * acc_x + ty * acc_y
        h1_ddot = normal_acc - kappa * along * arc_rate
        along_dot = tangent_acc + kappa * arc_rate * h1_dot
        curvature_terms = -kappa * arc_rate * tangent_acc - kappa * (
            2 * along * along_dot / shrink + along**2 * kappa * h1_dot / shrink**2
        )
        wanted_h1 = -ki * h1_ddot - kv * h1_dot - kp * h1
        wanted_h2 = -k1 * v0_dot - k0 * (m[FORWARD_SPEED] - desired_speed[b])
        rhs1 = wanted_h1 - (-ty * drift_x + tx * drift_y) - curvature_terms
        rhs2 = wanted_h2 - speed_drift
        ux, uy = math.cos(phi), math.sin(phi)
        along_body = (-ty * ux + tx * uy) / mass  # n̂·u / M
        aligned = turning * max(ty * uy + tx * ux, min_alignment)  # n̂·n floored
        a00, a01, a10 = along_body + aligned, along_body - aligned, 1.0 / mass  # a11 = a10
        det = a00 * a10 - a01 * a10
        rates = ((a10 * rhs1 - a01 * rhs2) / det, (a00 * rhs2 - a10 * rhs1) / det)
        for i in range(2):
            lam = traction_damping * zero[i]
            value = rates[i] * gain[i] / (gain[i] ** 2 + lam**2)
            if math.isnan(value):
                value = 0.0
            out[b, i] = min(max(value, -torque_max), torque_max)
    return out
