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

import weakref
from dataclasses import dataclass

import numpy as np

from formation_env import measure, observation_spec
from formation_env.dynamics.kernel import PLANTS
from formation_env.params import RobotParams, TractionParams
from formation_env.sim import BatchSim


def _channels(buffer: str, first: int, count: int = 1, doc: str = "") -> property:
    """A read-only field of the view: channels ``first`` (``count`` > 1: a vector) of one of
    its measurement buffers."""
    index = first if count == 1 else slice(first, first + count)

    def get(self: FormationView) -> np.ndarray:
        return getattr(self, buffer)[..., index]

    return property(get, doc=doc)


@dataclass(frozen=True)
class FormationView:
    """Batched over B formations of R robots (robot 0 the leader, F = R − 1 followers).

    The measured fields are read-only views into two buffers filled by one compiled call
    (:func:`formation_env.measure.measure`): ``motion`` (B, R, channels) and ``errors``
    (B, F, 3). A view is a snapshot: the next step fills new buffers (copy a field to keep it
    without keeping the whole buffer alive)."""

    time: np.ndarray  # (B,) s
    control_dt: float  # s
    plant: str
    motion: np.ndarray  # (B, R, measure.MOTION_CHANNELS)
    errors: np.ndarray  # (B, F, 3): l, ψ, γ
    parents: np.ndarray  # (R,) direct leader of each robot, −1 for the leader
    desired_distance: np.ndarray  # (F,) l_d, m
    desired_bearing: np.ndarray  # (F,) ψ_d, rad
    leader_speed: np.ndarray  # (B,) the leader's desired speed, m/s
    path_index: np.ndarray  # (B,) entry of the scenario's path family the leader follows
    # --- the model a model-based controller may know (with ``mu`` below); the scenario's
    # ``controller_model`` may make it differ from the plant (model mismatch) -------------
    robot: RobotParams
    traction: TractionParams
    offset: float  # look-ahead distance from the axle centre P0: L or L + d, m
    mu_scale: float = 1.0  # the told μ over the true μ (the buffer holds the truth)
    noisy_sensors: bool = False  # the scenario's sensors are noisy (formation_env.sensor_noise)

    position = _channels("motion", measure.POSITION, 2, "(B, R, 2) reference point: P0 "
                         "(kinematic) or Pc, m")  # fmt: skip
    heading = _channels("motion", measure.HEADING, 1, "(B, R) rad (unwrapped)")
    velocity = _channels("motion", measure.VELOCITY, 2, "(B, R, 2) true velocity of the "
                         "reference point, m/s")  # fmt: skip
    turn_rate = _channels("motion", measure.TURN_RATE, 1, "(B, R) rad/s")
    forward_speed = _channels("motion", measure.FORWARD_SPEED, 1, "(B, R) v0, m/s")
    turn_acceleration = _channels("motion", measure.TURN_ACCELERATION, 1, "(B, R) rad/s²")
    wheel_speeds = _channels("motion", measure.WHEEL_SPEEDS, 2, "(B, R, 2) rad/s (zeros on "
                             "the kinematic plant)")  # fmt: skip
    look_ahead = _channels("motion", measure.LOOK_AHEAD, 2, "(B, R, 2) look-ahead points, m")
    look_ahead_velocity = _channels("motion", measure.LOOK_AHEAD_VELOCITY, 2, "(B, R, 2) m/s")
    look_ahead_acceleration = _channels(
        "motion", measure.LOOK_AHEAD_ACCELERATION, 2, "(B, R, 2) m/s²"
    )
    applied_torque = _channels("motion", measure.APPLIED_TORQUE, 2, "(B, R, 2) N·m, mean "
                               "over the last control step")  # fmt: skip
    last_action = _channels("motion", measure.LAST_ACTION, 2, "(B, R, 2) the last actions "
                            "after clipping")  # fmt: skip

    @property
    def mu(self) -> np.ndarray:
        """(B, R) friction coefficient under each robot, as the laws are told: the truth (the
        buffer's channel) times ``mu_scale`` (the scenario's controller_model)."""
        true_mu = self.motion[..., measure.MU]
        return true_mu if self.mu_scale == 1.0 else true_mu * self.mu_scale

    distance = _channels("errors", measure.DISTANCE, 1, "(B, F) l to the direct leader, m")
    bearing = _channels("errors", measure.BEARING, 1, "(B, F) ψ, rad")
    relative_heading = _channels("errors", measure.RELATIVE_HEADING, 1, "(B, F) γ = θ_k + ψ "
                                 "− θ_j, rad")  # fmt: skip

    @property
    def batch_size(self) -> int:
        return self.time.shape[0]

    @property
    def num_followers(self) -> int:
        return self.errors.shape[1]


def formation_view(sim: BatchSim) -> FormationView:
    """Measure every formation of ``sim`` (no state changes; one compiled call,
    :func:`formation_env.measure.measure`)."""
    motion, errors = measurement_buffers(sim)
    measure.measure(sim.arrays, motion, errors)
    return measured_view(sim, motion, errors)


def told_motion(view: FormationView) -> np.ndarray:
    """The view's motion buffer as a model-based law may read it: its μ channel the told μ
    (``view.mu``); the buffer itself when the laws are told the true μ."""
    if view.mu_scale == 1.0:
        return view.motion
    motion = view.motion.copy()
    motion[..., measure.MU] *= view.mu_scale
    return motion


def measurement_buffers(sim: BatchSim) -> tuple[np.ndarray, np.ndarray]:
    """Fresh (unfilled) ``motion`` and ``errors`` buffers for :func:`measure.measure`."""
    batch, robots = sim.batch_size, sim.num_robots
    return np.empty((batch, robots, measure.MOTION_CHANNELS)), np.empty((batch, robots - 1, 3))


def measured_view(sim: BatchSim, motion: np.ndarray, errors: np.ndarray) -> FormationView:
    """The view of ``sim`` over buffers that :func:`measure.measure` has just filled (made
    read-only here: the view is a snapshot). The model fields and ``mu`` are what the
    scenario's ``controller_model`` tells the laws (the plant's own by default)."""
    return snapshot_view(sim, view_parts(sim, motion, errors))


def view_parts(sim: BatchSim, motion: np.ndarray, errors: np.ndarray) -> tuple:
    """What :func:`snapshot_view` needs to build the view of this moment later: the simulator's
    time, leader speeds and path indices (BatchSim replaces these arrays, never changes them in
    place) and the filled measurement buffers."""
    return (sim.time, sim.leader_speed, sim.path_index, motion, errors)


def snapshot_view(sim: BatchSim, parts: tuple) -> FormationView:
    """:func:`measured_view` of the moment :func:`view_parts` gave ``parts``."""
    time, leader_speed, path_index, motion, errors = parts
    s = sim.scenario
    motion.setflags(write=False)
    errors.setflags(write=False)
    constants = _VIEW_CONSTANTS.get(sim)
    if constants is None:
        constants = _VIEW_CONSTANTS[sim] = {
            "control_dt": s.sim.control_dt,
            "plant": sim.plant,
            "parents": sim.parents,
            "desired_distance": sim.desired_distance,
            "desired_bearing": sim.desired_bearing,
            "robot": s.model_robot,
            "traction": s.model_traction,
            "offset": sim.look_ahead_offset,
            "mu_scale": s.controller_model.mu_scale,
            "noisy_sensors": s.sensor_noise.active,
        }
    # The frozen dataclass's fields set directly: its __init__ (one object.__setattr__ per
    # field) cost ~2 µs a step at batch 1. Every field is set, as __init__ would.
    view = object.__new__(FormationView)
    view.__dict__.update(constants)
    fields = view.__dict__
    fields["time"], fields["leader_speed"], fields["path_index"] = time, leader_speed, path_index
    fields["motion"], fields["errors"] = motion, errors
    return view


_VIEW_CONSTANTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
"""Per simulator, the view fields fixed at its construction."""


# --- the follower observation vector of the RL faces (declared in observation_spec) --------
def observation_fields(
    slip_signals: bool = False, true_mu: bool = False, residual: bool = False
) -> tuple[observation_spec.ObservationField, ...]:
    """Every entry of the follower observation with these options, in order (see
    :mod:`formation_env.observation_spec`)."""
    return observation_spec.fields(slip_signals, true_mu, residual)


def follower_observations(
    view: FormationView,
    slip_signals: bool = False,
    true_mu: bool = False,
    residual_action: np.ndarray | None = None,
) -> np.ndarray:
    """(B, F, n) follower observations in each follower's own frame, entries as
    :func:`observation_fields` lists them (one compiled call,
    :func:`formation_env.measure.observations`). ``residual_action`` (B, F, 2): the residual
    baseline's NORMALISED action on this view, appended (the ``residual`` block). Not yet
    finite-clipped: see :func:`formation_env.episode.finite_observations`."""
    options = measure.observation_options(view.robot, view.traction, slip_signals, true_mu)
    observations = measure.observations(
        view.motion, view.errors, view.parents, view.desired_distance, view.desired_bearing,
        PLANTS[view.plant], options,
    )  # fmt: skip
    if residual_action is None:
        return observations
    return np.concatenate([observations, residual_action], axis=-1)
