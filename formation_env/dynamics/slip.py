"""Dynamic WMR with wheel slip (docs/physics.md, paper B eq. 3–8).

State (xc, yc, φ, ẋc, ẏc, φ̇, ω1, ω2); input wheel torques (τ1, τ2). The body moves under the
traction forces of the Pacejka model: longitudinal F1, F2 at the wheels from their slip ratios,
lateral F3 at the axle from the slip angle.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from formation_env.dynamics.fast_math import fast_atan, fast_sincos
from formation_env.dynamics.traction import pacejka, pacejka_compiled
from formation_env.params import GRAVITY, RobotParams, TractionParams

STATE_FIELDS = (
    "xc", "yc", "heading", "xc_dot", "yc_dot", "heading_rate",
    "wheel_speed_right", "wheel_speed_left",
)  # fmt: skip


def _make_rhs(magic, sincos, slip_angle_of):
    """The slip RHS written once over the given primitives (numpy's, or the kernel's)."""

    def slip_rhs(
        phi, vx, vy, phi_dot, w1, w2, tau1, tau2,
        mass, inertia, wheel_inertia, radius, half_axle, offset,
        stiffness, shape, curvature, v_eps, mu,
    ):  # fmt: skip
        """The 8 state derivatives; scalars (compiled) or arrays."""
        sin_phi, cos_phi = sincos(phi)
        v0 = vx * cos_phi + vy * sin_phi
        v1 = v0 + half_axle * phi_dot  # right wheel ground speed
        v2 = v0 - half_axle * phi_dot  # left wheel ground speed
        lateral = -vx * sin_phi + vy * cos_phi - offset * phi_dot  # η̇ at P0
        slip1 = (radius * w1 - v1) / np.maximum(np.abs(v1), v_eps)
        slip2 = (radius * w2 - v2) / np.maximum(np.abs(v2), v_eps)
        slip_angle = slip_angle_of(lateral, np.maximum(np.abs(v0), v_eps))
        wheel_peak = mu * mass * GRAVITY * 0.5
        force1 = magic(slip1, stiffness, shape, curvature, wheel_peak)
        force2 = magic(slip2, stiffness, shape, curvature, wheel_peak)
        force3 = -magic(slip_angle, stiffness, shape, curvature, 2.0 * wheel_peak)
        longitudinal = force1 + force2
        return (
            vx,
            vy,
            phi_dot,
            (longitudinal * cos_phi - force3 * sin_phi) / mass,
            (longitudinal * sin_phi + force3 * cos_phi) / mass,
            ((force1 - force2) * half_axle - force3 * offset) / inertia,
            (tau1 - radius * force1) / wheel_inertia,
            (tau2 - radius * force2) / wheel_inertia,
        )

    return slip_rhs


def _numpy_sincos(angle):
    return np.sin(angle), np.cos(angle)


@njit(cache=True, inline="always")
def _compiled_slip_angle(lateral, forward):
    return fast_atan(lateral / forward)  # forward >= v_eps > 0, so atan2 = atan of the ratio


slip_rhs = _make_rhs(pacejka, _numpy_sincos, np.arctan2)
slip_rhs_compiled = njit(cache=True, inline="always")(
    _make_rhs(pacejka_compiled, fast_sincos, _compiled_slip_angle)
)


def derivatives(
    state: np.ndarray,
    torque: np.ndarray,
    robot: RobotParams,
    traction: TractionParams,
    mu: np.ndarray | float,
) -> np.ndarray:
    """q̇ for state (..., 8), wheel torques (..., 2) in N·m and friction coefficient μ (...)."""
    state = np.asarray(state, dtype=float)
    torque = np.asarray(torque, dtype=float)
    out = slip_rhs(
        state[..., 2], state[..., 3], state[..., 4], state[..., 5], state[..., 6], state[..., 7],
        torque[..., 0], torque[..., 1],
        robot.mass, robot.inertia, robot.wheel_inertia, robot.wheel_radius, robot.half_axle,
        robot.com_offset, traction.stiffness, traction.shape, traction.curvature,
        traction.velocity_epsilon, np.asarray(mu, dtype=float),
    )  # fmt: skip
    return np.stack(np.broadcast_arrays(*out), axis=-1)
