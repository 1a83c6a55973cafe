"""What a policy may read about a batch of formations: :class:`FormationView`.

The view holds measured motion (poses, true pose rates, wheel speeds, look-ahead points with
their velocity and acceleration), the formation errors (l, ψ, γ) and the formation's
specification. It also carries the MODEL a model-based controller is allowed to know (nominal
robot and traction parameters, μ under each robot); a controller that uses it says so in its
``requires``. Nothing here is env-internal state: the env faces build their flat observation
vectors from the same view.

Accelerations are the true ones under the inputs currently held (the last applied wheel torque
or command), i.e. what an IMU on each robot measures; the leader broadcasts its own
(paper A: "(v_L, ω_L) can be measured and passed to each follower").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formation_env.dynamics import kinematic, rigid, slip
from formation_env.dynamics.quantities import look_ahead_motion, look_ahead_offset
from formation_env.params import RobotParams, TractionParams
from formation_env.sim import BatchSim


@dataclass(frozen=True)
class FormationView:
    """Batched over B formations of R robots (robot 0 the leader, F = R − 1 followers)."""

    time: np.ndarray  # (B,) s
    control_dt: float  # s
    plant: str
    position: np.ndarray  # (B, R, 2) reference point: P0 (kinematic) or Pc, m
    heading: np.ndarray  # (B, R) rad (unwrapped)
    velocity: np.ndarray  # (B, R, 2) true velocity of the reference point, m/s
    turn_rate: np.ndarray  # (B, R) rad/s
    forward_speed: np.ndarray  # (B, R) v0, m/s
    turn_acceleration: np.ndarray  # (B, R) rad/s²
    wheel_speeds: np.ndarray  # (B, R, 2) rad/s (zeros on the kinematic plant)
    look_ahead: np.ndarray  # (B, R, 2) look-ahead points, m
    look_ahead_velocity: np.ndarray  # (B, R, 2) m/s
    look_ahead_acceleration: np.ndarray  # (B, R, 2) m/s²
    distance: np.ndarray  # (B, F) l to the direct leader, m
    bearing: np.ndarray  # (B, F) ψ, rad
    relative_heading: np.ndarray  # (B, F) γ = θ_k + ψ − θ_j, rad
    parents: np.ndarray  # (R,) direct leader of each robot, −1 for the leader
    desired_distance: np.ndarray  # (F,) l_d, m
    desired_bearing: np.ndarray  # (F,) ψ_d, rad
    leader_speed: np.ndarray  # (B,) the leader's desired speed, m/s
    path_index: np.ndarray  # (B,) entry of the scenario's path family the leader follows
    applied_torque: np.ndarray  # (B, R, 2) N·m, mean over the last control step
    last_action: np.ndarray  # (B, R, 2) the last actions after clipping
    # --- the model a model-based controller may know -------------------------------------
    robot: RobotParams
    traction: TractionParams
    mu: np.ndarray  # (B, R) friction coefficient under each robot
    offset: float  # look-ahead distance from the axle centre P0: L or L + d, m

    @property
    def batch_size(self) -> int:
        return self.time.shape[0]

    @property
    def num_followers(self) -> int:
        return self.distance.shape[1]


def formation_view(sim: BatchSim) -> FormationView:
    """Measure every formation of ``sim`` (no state changes)."""
    s = sim.scenario
    state = sim.state
    motion = sim.kinematics()
    held = sim.applied_torque
    command = sim.last_action if sim.plant == "kinematic" else None
    if sim.plant == "kinematic":
        derivative = kinematic.derivatives(state, sim.last_action, s.robot)
        turn_acceleration = np.zeros(state.shape[:2])
        wheels = np.zeros((*state.shape[:2], 2))
    elif sim.plant == "rigid":
        derivative = rigid.derivatives(state, held, s.robot)
        turn_acceleration = s.robot.wheel_radius * (derivative[..., 3] - derivative[..., 4])
        turn_acceleration = turn_acceleration / (2 * s.robot.half_axle)
        wheels = state[..., 3:5]
    else:
        derivative = slip.derivatives(state, held, s.robot, s.traction, sim.mu)
        turn_acceleration = derivative[..., 5]
        wheels = state[..., 6:8]
    point, point_velocity, point_acceleration = look_ahead_motion(
        state, derivative, sim.plant, s.robot, command
    )
    distance, bearing, gamma = sim.formation_errors()
    return FormationView(
        time=sim.time.copy(),
        control_dt=s.sim.control_dt,
        plant=sim.plant,
        position=motion.position.copy(),
        heading=motion.heading.copy(),
        velocity=motion.velocity,
        turn_rate=motion.turn_rate,
        forward_speed=motion.forward_speed,
        turn_acceleration=turn_acceleration,
        wheel_speeds=np.array(wheels),
        look_ahead=point,
        look_ahead_velocity=point_velocity,
        look_ahead_acceleration=point_acceleration,
        distance=distance,
        bearing=bearing,
        relative_heading=gamma,
        parents=np.asarray((-1, *s.parents)),
        desired_distance=np.asarray(s.desired_distance, dtype=float),
        desired_bearing=np.asarray(s.desired_bearing, dtype=float),
        leader_speed=sim.leader_speed.copy(),
        path_index=sim.path_index.copy(),
        applied_torque=held.copy(),
        last_action=sim.last_action.copy(),
        robot=s.robot,
        traction=s.traction,
        mu=sim.mu.copy(),
        offset=look_ahead_offset(sim.plant, s.robot),
    )


# --- the follower observation vector of the RL faces -----------------------------------------
OBSERVATION_FIELDS: tuple[tuple[str, str], ...] = (
    ("distance_error", "e_l = l − l_d, m"),
    ("bearing_error", "e_ψ = wrap(ψ − ψ_d), rad"),
    ("distance_rate", "l̇, m/s"),
    ("bearing_rate", "ψ̇, rad/s"),
    ("sin_relative_heading", "sin γ, γ = θ_K + ψ − θ_j"),
    ("cos_relative_heading", "cos γ"),
    ("forward_speed", "own v0, m/s"),
    ("turn_rate", "own φ̇, rad/s"),
    ("lateral_velocity", "own η̇ at P0, m/s (0 without slip)"),
    ("wheel_speed_right", "ω1, rad/s (0 on the kinematic plant)"),
    ("wheel_speed_left", "ω2, rad/s (0 on the kinematic plant)"),
    ("leader_speed", "direct leader's v0 (broadcast), m/s"),
    ("leader_turn_rate", "direct leader's φ̇ (broadcast), rad/s"),
    ("leader_acceleration_x", "direct leader's look-ahead acceleration, own frame x, m/s²"),
    ("leader_acceleration_y", "… own frame y, m/s²"),
    ("leader_turn_acceleration", "direct leader's φ̈ (broadcast), rad/s²"),
    ("distance", "l, m (with e_l it gives l_d)"),
    ("sin_bearing", "sin ψ (the l-ψ kinematics depend on ψ itself, not only on e_ψ)"),
    ("cos_bearing", "cos ψ"),
)
SLIP_FIELDS: tuple[tuple[str, str], ...] = (
    ("slip_ratio_right", "sr1 (slip plant; 0 otherwise)"),
    ("slip_ratio_left", "sr2"),
    ("slip_angle", "sa, rad"),
)
MU_FIELD = (("mu_estimate", "μ under the robot (exact; add noise for an estimate)"),)


RESIDUAL_FIELDS = (
    ("residual_action_0", "residual baseline's action / scale: τ_R/τ_max (or v/v_max)"),
    ("residual_action_1", "… τ_L/τ_max (or ω/ω_max)"),
)


def observation_fields(
    slip_signals: bool, mu_estimate: bool, residual: bool = False
) -> tuple[tuple[str, str], ...]:
    """(name, meaning and unit) of every entry of the follower observation, in order."""
    return (
        OBSERVATION_FIELDS
        + (SLIP_FIELDS if slip_signals else ())
        + (MU_FIELD if mu_estimate else ())
        + (RESIDUAL_FIELDS if residual else ())
    )


def _in_frame(vectors: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """World vectors (..., 2) expressed in the frame of heading (...)."""
    c, s = np.cos(heading), np.sin(heading)
    return np.stack(
        [c * vectors[..., 0] + s * vectors[..., 1], -s * vectors[..., 0] + c * vectors[..., 1]],
        axis=-1,
    )


def follower_observations(
    view: FormationView, slip_signals: bool = False, mu_estimate: bool = False
) -> np.ndarray:
    """(B, F, n) follower observations in each follower's own frame (see OBSERVATION_FIELDS)."""
    from formation_env.dynamics.quantities import slip_angle, slip_ratios
    from formation_env.geometry import wrap_angle

    parents = view.parents[1:]
    heading = view.heading[:, 1:]
    rho = view.look_ahead[:, 1:] - view.look_ahead[:, parents]
    rho_dot = view.look_ahead_velocity[:, 1:] - view.look_ahead_velocity[:, parents]
    l = np.maximum(view.distance, 1e-9)
    distance_rate = np.sum(rho * rho_dot, axis=-1) / l
    bearing_rate = (rho[..., 0] * rho_dot[..., 1] - rho[..., 1] * rho_dot[..., 0]) / l**2
    bearing_rate = bearing_rate - view.turn_rate[:, parents]
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    lateral = np.sum(view.velocity[:, 1:] * normal, axis=-1)
    if view.plant != "kinematic":
        lateral = lateral - view.robot.com_offset * view.turn_rate[:, 1:]
    leader_acc = _in_frame(view.look_ahead_acceleration[:, parents], heading)
    columns = [
        view.distance - view.desired_distance,
        wrap_angle(view.bearing - view.desired_bearing),
        distance_rate,
        bearing_rate,
        np.sin(view.relative_heading),
        np.cos(view.relative_heading),
        view.forward_speed[:, 1:],
        view.turn_rate[:, 1:],
        lateral,
        view.wheel_speeds[:, 1:, 0],
        view.wheel_speeds[:, 1:, 1],
        view.forward_speed[:, parents],
        view.turn_rate[:, parents],
        leader_acc[..., 0],
        leader_acc[..., 1],
        view.turn_acceleration[:, parents],
        view.distance,
        np.sin(view.bearing),
        np.cos(view.bearing),
    ]
    if slip_signals:
        if view.plant == "slip":
            state = np.concatenate(
                [view.position[:, 1:], heading[..., None], view.velocity[:, 1:],
                 view.turn_rate[:, 1:, None], view.wheel_speeds[:, 1:]], axis=-1,
            )  # fmt: skip
            ratios = slip_ratios(state, view.robot, view.traction)
            columns += [
                ratios[..., 0],
                ratios[..., 1],
                slip_angle(state, view.robot, view.traction),
            ]
        else:
            columns += [np.zeros_like(lateral)] * 3
    if mu_estimate:
        columns.append(view.mu[:, 1:])
    return np.stack(columns, axis=-1)
