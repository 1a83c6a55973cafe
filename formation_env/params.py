"""Physical and numerical parameters (docs/physics.md), as frozen, validated dataclasses.

Every field is in SI units. A bad value raises ``ValueError`` naming the field, the value and
the allowed range at construction, so a mistyped scenario never reaches the physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from formation_env.field_types import ScenarioError, coerce_fields

GRAVITY = 9.81  # m/s², docs/physics.md


def _check(obj: Any, name: str, low: float, high: float, *, open_low: bool = True) -> None:
    value = getattr(obj, name)
    ok = math.isfinite(value) and (value > low if open_low else value >= low) and value <= high
    if not ok:
        bracket = "(" if open_low else "["
        raise ScenarioError(
            type(obj).__name__, name, value, f"{bracket}{low}, {high}]", range_=True
        )


@dataclass(frozen=True)
class RobotParams:
    """A differential-drive wheeled mobile robot (default: a Jackal-class UGV, docs/physics.md)."""

    mass: float = 17.0
    """M, total mass (kg)."""
    inertia: float = 0.6
    """I, yaw moment of inertia about the centre of mass Pc (kg·m²)."""
    wheel_inertia: float = 0.04
    """Iw, spin inertia of one drive wheel plus its reflected rotor (kg·m²)."""
    wheel_radius: float = 0.098
    """r, wheel radius (m)."""
    half_axle: float = 0.1875
    """b, half the distance between the two drive wheels (m)."""
    com_offset: float = 0.05
    """d, distance of the centre of mass Pc ahead of the axle centre P0 (m)."""
    look_ahead: float = 0.3
    """L, look-ahead distance of the controlled point, from Pc (dynamic) or P0 (kinematic) (m)."""
    torque_max: float = 10.0
    """Bound on each wheel torque |τ_i| (N·m)."""
    speed_max: float = 3.0
    """Bound on the unicycle forward-speed command |v| (m/s)."""
    turn_rate_max: float = 4.0
    """Bound on the unicycle turn-rate command |ω| (rad/s)."""

    def __post_init__(self) -> None:
        coerce_fields(self, "RobotParams")
        _check(self, "mass", 0.0, 1e4)
        _check(self, "inertia", 0.0, 1e4)
        _check(self, "wheel_inertia", 0.0, 1e2)
        _check(self, "wheel_radius", 0.0, 5.0)
        _check(self, "half_axle", 0.0, 5.0)
        _check(self, "com_offset", 0.0, 5.0, open_low=False)
        _check(self, "look_ahead", 0.0, 10.0)
        _check(self, "torque_max", 0.0, 1e4)
        _check(self, "speed_max", 0.0, 100.0)
        _check(self, "turn_rate_max", 0.0, 100.0)

    @property
    def normal_load(self) -> float:
        """N = M g / 2, the normal load on each drive wheel (N)."""
        return self.mass * GRAVITY / 2.0


@dataclass(frozen=True)
class TractionParams:
    """Pacejka magic-formula traction (docs/physics.md), "dry" shape by default.

    The peak force is μ·N per wheel longitudinally and μ·M·g for the axle laterally; μ itself
    belongs to the terrain (the scenario), not to these shape parameters.
    """

    stiffness: float = 10.0
    """B (= K3), stiffness factor (per unit slip ratio, or per radian of slip angle)."""
    shape: float = 1.9
    """C (= K2), shape factor."""
    curvature: float = 0.97
    """E (= K4), curvature factor."""
    velocity_epsilon: float = 0.2
    """v_eps, the speed floor in the slip-ratio and slip-angle denominators (m/s), docs/physics.md.
    The simulator and every model-based controller use this one value."""

    def __post_init__(self) -> None:
        coerce_fields(self, "TractionParams")
        _check(self, "stiffness", 0.0, 1e4)
        _check(self, "shape", 0.0, 2.0)
        _check(self, "curvature", -10.0, 1.0, open_low=False)
        _check(self, "velocity_epsilon", 0.0, 10.0)


@dataclass(frozen=True)
class InnerLoopParams:
    """Wheel-speed PI loop turning unicycle commands (v, ω) into wheel torques (docs/physics.md).

    Runs at the physics rate inside the compiled kernel: ω_i,ref = (v ± b ω)/r,
    τ_i = kp (ω_i,ref − ω_i) + ki ∫(ω_i,ref − ω_i), clipped to ±τ_max with anti-windup.
    """

    proportional_gain: float = 3.0
    """kp (N·m per rad/s of wheel-speed error)."""
    integral_gain: float = 30.0
    """ki (N·m per rad of integrated wheel-speed error)."""

    def __post_init__(self) -> None:
        coerce_fields(self, "InnerLoopParams")
        _check(self, "proportional_gain", 0.0, 1e4, open_low=False)
        _check(self, "integral_gain", 0.0, 1e5, open_low=False)


INTEGRATORS = ("rk4", "euler")


@dataclass(frozen=True)
class SimParams:
    """Time steps and numerical safeguards of the batched simulator."""

    physics_dt: float = 1e-3
    """Physics substep (s). RK4 at 1 ms: 0.27 mm over 20 s against Radau (docs/physics.md)."""
    control_dt: float = 0.02
    """Control step (s): actions are held constant over it. A whole multiple of physics_dt."""
    integrator: str = "rk4"
    """Substep scheme for the dynamic plants: "rk4" (default) or "euler" (for studies only).
    The kinematic unicycle is integrated exactly whatever this says."""
    fast_rhs: bool = False
    """Opt-in: the slip plant's RHS with approximate atan/sin (fast_math.approx_*: relative
    error ~1e-12, FMA Horner steps of lower degree; docs/physics.md states the tolerance) for
    throughput, e.g. training. False (default): the exact RHS, a few ulps from numpy's."""
    divergence_position: float = 1e5
    """A formation whose |position| exceeds this (m) is flagged diverged and frozen (at most
    1e9 m, so that every distance the reward squares stays finite)."""
    divergence_speed: float = 1e4
    """A formation whose |speed| or |wheel speed| exceeds this (m/s, rad/s) is flagged diverged.
    High on purpose: a wheel spinning out under full torque on ice legitimately reaches
    thousands of rad/s (the model has no motor speed limit), and that is physics, not a blow-up."""

    def __post_init__(self) -> None:
        coerce_fields(self, "SimParams")
        _check(self, "physics_dt", 0.0, 1.0)
        _check(self, "control_dt", 0.0, 10.0)
        if self.integrator not in INTEGRATORS:
            raise ScenarioError(
                "SimParams", "integrator", self.integrator, f"one of {list(INTEGRATORS)}"
            )
        ratio = self.control_dt / self.physics_dt
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ScenarioError(
                "SimParams", "control_dt", self.control_dt,
                f"a whole multiple (>= 1) of physics_dt = {self.physics_dt!r}",
            )  # fmt: skip
        _check(self, "divergence_position", 0.0, 1e9)
        _check(self, "divergence_speed", 0.0, 1e9)

    @property
    def substeps(self) -> int:
        """Physics substeps per control step."""
        return int(round(self.control_dt / self.physics_dt))


# --- the packed parameter row read by the compiled kernel ------------------------------------
# One float64 row per robot, so that formations in a batch may differ (domain randomisation).
MASS, INERTIA, WHEEL_INERTIA, WHEEL_RADIUS, HALF_AXLE, COM_OFFSET = 0, 1, 2, 3, 4, 5
LOOK_AHEAD, TORQUE_MAX, SPEED_MAX, TURN_RATE_MAX = 6, 7, 8, 9
STIFFNESS, SHAPE, CURVATURE, VELOCITY_EPSILON = 10, 11, 12, 13
PI_KP, PI_KI = 14, 15
NUM_PARAMS = 16


def pack(
    robot: RobotParams,
    traction: TractionParams | None = None,
    inner_loop: InnerLoopParams | None = None,
) -> np.ndarray:
    """The (NUM_PARAMS,) float64 row the compiled kernel reads for one robot."""
    traction = traction or TractionParams()
    inner_loop = inner_loop or InnerLoopParams()
    row = np.empty(NUM_PARAMS)
    row[MASS], row[INERTIA], row[WHEEL_INERTIA] = robot.mass, robot.inertia, robot.wheel_inertia
    row[WHEEL_RADIUS], row[HALF_AXLE], row[COM_OFFSET] = (
        robot.wheel_radius,
        robot.half_axle,
        robot.com_offset,
    )
    row[LOOK_AHEAD], row[TORQUE_MAX] = robot.look_ahead, robot.torque_max
    row[SPEED_MAX], row[TURN_RATE_MAX] = robot.speed_max, robot.turn_rate_max
    row[STIFFNESS], row[SHAPE] = traction.stiffness, traction.shape
    row[CURVATURE], row[VELOCITY_EPSILON] = traction.curvature, traction.velocity_epsilon
    row[PI_KP], row[PI_KI] = inner_loop.proportional_gain, inner_loop.integral_gain
    return row


def as_dict(obj: Any) -> dict[str, Any]:
    """Field name → value, for YAML/JSON."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}
