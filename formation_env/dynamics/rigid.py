"""Dynamic WMR without slip (docs/physics.md; Sarkar, Yun & Kumar 1994; paper B example 1).

State (xc, yc, φ, ω1, ω2): the centre of mass Pc, the heading, the wheel speeds (wheel 1 right).
Pure rolling and no lateral slip make q̇ = S(q) ν with ν = (ω1, ω2); the reduced dynamics are
(SᵀMS) ν̇ + (SᵀMṠ) ν = τ.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from formation_env.dynamics.fast_math import fast_sincos
from formation_env.params import RobotParams

STATE_FIELDS = ("xc", "yc", "heading", "wheel_speed_right", "wheel_speed_left")


def _make_rhs(sincos):
    """The no-slip RHS written once over the given sin/cos (numpy's, or the kernel's)."""

    def rigid_rhs(phi, w1, w2, tau1, tau2, mass, inertia, wheel_inertia, radius, half_axle, offset):
        """(ẋc, ẏc, φ̇, ω̇1, ω̇2); scalars (compiled) or arrays."""
        c = radius / (2.0 * half_axle)
        sin_phi, cos_phi = sincos(phi)
        x_dot = c * (
            (half_axle * cos_phi - offset * sin_phi) * w1
            + (half_axle * cos_phi + offset * sin_phi) * w2
        )
        y_dot = c * (
            (half_axle * sin_phi + offset * cos_phi) * w1
            + (half_axle * sin_phi - offset * cos_phi) * w2
        )
        phi_dot = c * (w1 - w2)
        k = radius * radius / (4.0 * half_axle * half_axle)
        b2, d2 = half_axle * half_axle, offset * offset
        m11 = wheel_inertia + k * (inertia + mass * b2 + mass * d2)
        m12 = k * (mass * b2 - mass * d2 - inertia)
        # SᵀMṠν = (M d r³ / 4b²)(ω1 − ω2)·[ω2, −ω1]: the centripetal coupling of the offset mass.
        q = mass * offset * radius * k * (w1 - w2)
        rhs1 = tau1 - q * w2
        rhs2 = tau2 + q * w1
        det = m11 * m11 - m12 * m12
        return (
            x_dot,
            y_dot,
            phi_dot,
            (m11 * rhs1 - m12 * rhs2) / det,
            (m11 * rhs2 - m12 * rhs1) / det,
        )

    return rigid_rhs


def _numpy_sincos(angle):
    return np.sin(angle), np.cos(angle)


rigid_rhs = _make_rhs(_numpy_sincos)
rigid_rhs_compiled = njit(cache=True, inline="always")(_make_rhs(fast_sincos))


def derivatives(state: np.ndarray, torque: np.ndarray, robot: RobotParams) -> np.ndarray:
    """q̇ for state (..., 5) = (xc, yc, φ, ω1, ω2) and wheel torques (..., 2) = (τ1, τ2) in N·m."""
    state = np.asarray(state, dtype=float)
    torque = np.asarray(torque, dtype=float)
    out = rigid_rhs(
        state[..., 2], state[..., 3], state[..., 4], torque[..., 0], torque[..., 1],
        robot.mass, robot.inertia, robot.wheel_inertia, robot.wheel_radius, robot.half_axle,
        robot.com_offset,
    )  # fmt: skip
    return np.stack(np.broadcast_arrays(*out), axis=-1)
