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
        applied_torque=held.copy(),
        last_action=sim.last_action.copy(),
        robot=s.robot,
        traction=s.traction,
        mu=sim.mu.copy(),
        offset=look_ahead_offset(sim.plant, s.robot),
    )
