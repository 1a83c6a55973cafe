"""The slip model's jerk terms (:func:`baselines.models.slip_jerk`) for ONE robot in compiled
scalar code: what the slip-sensitive l-ψ law inverts. The magic formula and its slope use the
exact ``math`` functions (as numpy's do), not the kernel's fast approximations, so the law
agrees with its numpy reference to rounding (tests/test_lpsi_compiled.py).
"""

from __future__ import annotations

import math

from numba import njit

from formation_env.params import GRAVITY


@njit(cache=True, inline="always")
def _pacejka(slip, stiffness, shape, curvature, peak):
    bs = stiffness * slip
    phi = bs + curvature * (math.atan(bs) - bs)
    return peak * math.sin(shape * math.atan(phi))


@njit(cache=True, inline="always")
def _pacejka_slope(slip, stiffness, shape, curvature, peak):
    bs = stiffness * slip
    phi = bs + curvature * (math.atan(bs) - bs)
    dphi = stiffness * (1.0 - curvature + curvature / (1.0 + bs * bs))
    return peak * shape * math.cos(shape * math.atan(phi)) / (1.0 + phi * phi) * dphi


@njit(cache=True, inline="always")
def _floor(v, v_eps):
    """max(|v|, v_eps) and its slope (sign(v) above the floor, 0 below)."""
    if abs(v) > v_eps:
        return abs(v), (1.0 if v > 0 else -1.0)
    return max(abs(v), v_eps), 0.0


@njit(cache=True)
def slip_terms(phi, vx, vy, w, wheel1, wheel2, mu, model, traction):
    """The slip model at one robot's measured state (heading φ, Pc velocity (vx, vy), turn
    rate, wheel speeds, μ), ``model`` = (M, I, Iw, r, b, d, L, τ_max), ``traction`` = (B, C,
    E, v_eps). Returns (P̈x, P̈y, drift_x, drift_y, q1x, q1y, q2x, q2y, g1, g2, g01, g02, v̇0,
    speed_drift): the look-ahead point's acceleration, P⃛ = Q diag(g) τ + drift with Q's
    columns q1, q2, the torque → Ḟ gains g and their zero-slip values g0, the forward
    acceleration v̇0 and v̈0 = (g1 τ1 + g2 τ2)/M + speed_drift."""
    mass, inertia, wheel_inertia, r, b, d, look = (model[0], model[1], model[2], model[3],
                                                  model[4], model[5], model[6])  # fmt: skip
    stiffness, shape, curvature, v_eps = traction[0], traction[1], traction[2], traction[3]
    ux, uy = math.cos(phi), math.sin(phi)
    nx, ny = -uy, ux
    v0 = vx * ux + vy * uy
    lateral = vx * nx + vy * ny
    eta = lateral - d * w
    ground1, ground2 = v0 + b * w, v0 - b * w
    floor1, slope1 = _floor(ground1, v_eps)
    floor2, slope2 = _floor(ground2, v_eps)
    slip1, slip2 = (r * wheel1 - ground1) / floor1, (r * wheel2 - ground2) / floor2
    axle_floor, axle_slope = _floor(v0, v_eps)
    angle = math.atan2(eta, axle_floor)
    wheel_peak = mu * mass * GRAVITY / 2
    force1 = _pacejka(slip1, stiffness, shape, curvature, wheel_peak)
    force2 = _pacejka(slip2, stiffness, shape, curvature, wheel_peak)
    df1 = _pacejka_slope(slip1, stiffness, shape, curvature, wheel_peak)
    df2 = _pacejka_slope(slip2, stiffness, shape, curvature, wheel_peak)
    lateral_peak = mu * mass * GRAVITY
    force3 = -_pacejka(angle, stiffness, shape, curvature, lateral_peak)
    df3 = -_pacejka_slope(angle, stiffness, shape, curvature, lateral_peak)
    total = force1 + force2
    turn_acc = ((force1 - force2) * b - force3 * d) / inertia
    v0_dot = total / mass + w * lateral
    lateral_dot = force3 / mass - w * v0
    eta_dot = lateral_dot - d * turn_acc
    acc_x = (total * ux + force3 * nx) / mass + look * turn_acc * nx - look * w * w * ux
    acc_y = (total * uy + force3 * ny) / mass + look * turn_acc * ny - look * w * w * uy
    gd1, gd2 = v0_dot + b * turn_acc, v0_dot - b * turn_acc
    per1, per2 = r / (floor1 * wheel_inertia), r / (floor2 * wheel_inertia)
    free1 = (-(r * r * force1 / wheel_inertia + gd1) / floor1
             - (r * wheel1 - ground1) * slope1 * gd1 / floor1**2)  # fmt: skip
    free2 = (-(r * r * force2 / wheel_inertia + gd2) / floor2
             - (r * wheel2 - ground2) * slope2 * gd2 / floor2**2)  # fmt: skip
    g1, g2 = df1 * per1, df2 * per2
    rate1, rate2 = df1 * free1, df2 * free2
    zero = stiffness * shape * wheel_peak
    angle_dot = (axle_floor * eta_dot - eta * (axle_slope * v0_dot)) / (eta**2 + axle_floor**2)
    force3_dot = df3 * angle_dot
    arm = look * b / inertia
    q1x, q1y = ux / mass + arm * nx, uy / mass + arm * ny
    q2x, q2y = ux / mass - arm * nx, uy / mass - arm * ny
    rest_n = (force3_dot + w * total) / mass - look * force3_dot * d / inertia - look * w**3
    rest_u = -(w * force3) / mass - 3 * look * w * turn_acc
    drift_x = q1x * rate1 + q2x * rate2 + rest_n * nx + rest_u * ux
    drift_y = q1y * rate1 + q2y * rate2 + rest_n * ny + rest_u * uy
    # v̈0 = (Ḟ1 + Ḟ2)/M + φ̈ v_lat,c + φ̇ v̇_lat,c
    speed_drift = (rate1 + rate2) / mass + turn_acc * lateral + w * lateral_dot
    return (acc_x, acc_y, drift_x, drift_y, q1x, q1y, q2x, q2y, g1, g2, zero * per1,
            zero * per2, v0_dot, speed_drift)  # fmt: skip
