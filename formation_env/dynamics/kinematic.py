"""Kinematic unicycle (docs/physics.md, paper A): state (x, y, θ) of P0, input (v, ω).

ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω. With (v, ω) held over a step the motion is an arc, which
:func:`exact_step` integrates in closed form (no substeps, no integration error).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from formation_env.params import RobotParams

STATE_FIELDS = ("x", "y", "heading")


def unicycle_rhs(theta, v, omega):
    """(ẋ, ẏ, θ̇) of the unicycle; scalars (compiled) or arrays."""
    return v * np.cos(theta), v * np.sin(theta), omega * np.ones_like(theta)


def sinc_half(u):
    """sin(u)/u, with its Taylor series near 0 so that u → 0 stays exact to rounding."""
    small = np.abs(u) < 1e-4
    safe = np.where(small, 1.0, u)
    return np.where(small, 1.0 - u * u / 6.0, np.sin(safe) / safe)


def exact_step(x, y, theta, v, omega, dt):
    """Pose after ``dt`` s of constant (v, ω): the arc, via the chord form
    Δx = v dt cos(θ + ω dt/2) sinc(ω dt/2) (and sin for y), exact for every ω including 0."""
    half = 0.5 * omega * dt
    chord = v * dt * sinc_half(half)
    return x + chord * np.cos(theta + half), y + chord * np.sin(theta + half), theta + 2.0 * half


@njit(cache=True, inline="always")
def exact_step_compiled(x, y, theta, v, omega, dt):
    half = 0.5 * omega * dt
    u = half
    s = 1.0 - u * u / 6.0 if abs(u) < 1e-4 else np.sin(u) / u
    chord = v * dt * s
    return x + chord * np.cos(theta + half), y + chord * np.sin(theta + half), theta + 2.0 * half


def clip_command(command: np.ndarray, robot: RobotParams) -> np.ndarray:
    """(v, ω) clipped to |v| ≤ speed_max, |ω| ≤ turn_rate_max (docs/physics.md)."""
    command = np.asarray(command, dtype=float)
    bounds = np.array([robot.speed_max, robot.turn_rate_max])
    return np.clip(command, -bounds, bounds)


def derivatives(state: np.ndarray, command: np.ndarray, robot: RobotParams) -> np.ndarray:
    """q̇ for state (..., 3) = (x, y, θ) and command (..., 2) = (v, ω), clipped to the bounds."""
    state = np.asarray(state, dtype=float)
    v, omega = np.moveaxis(clip_command(command, robot), -1, 0)
    return np.stack(np.broadcast_arrays(*unicycle_rhs(state[..., 2], v, omega)), axis=-1)
