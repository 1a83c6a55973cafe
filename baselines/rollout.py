"""Run a leader policy and a follower policy on a BatchSim and record what happened."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from baselines.base import Policy
from formation_env.observe import FormationView, formation_view
from formation_env.scenario import Scenario
from formation_env.sensing import DelayLine, Sensing, sensor_seed
from formation_env.sim import BatchSim


@dataclass
class Trajectory:
    """Time series of a rollout, each array (T, B, ...)."""

    time: np.ndarray
    position: np.ndarray  # (T, B, R, 2) reference points
    heading: np.ndarray  # (T, B, R)
    look_ahead: np.ndarray  # (T, B, R, 2)
    desired: np.ndarray  # (T, B, R, 2) desired look-ahead points
    distance: np.ndarray  # (T, B, F) l
    bearing: np.ndarray  # (T, B, F) ψ
    procrustes: np.ndarray  # (T, B) d_P, m
    actions: np.ndarray  # (T, B, R, 2) as applied (after the policies, before the plant's clip)
    diverged: np.ndarray  # (B,)
    extras: dict[str, np.ndarray] = field(default_factory=dict)


def rollout(
    scenario: Scenario,
    leader: Policy,
    followers: Policy,
    batch_size: int = 1,
    seed: int | None = None,
    steps: int | None = None,
    record_every: int = 1,
    disturbance: Callable[[float], np.ndarray] | None = None,
    hook: Callable[[FormationView, BatchSim], None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> Trajectory:
    """Run ``steps`` control steps (default: the episode length) and record every
    ``record_every``-th step (the initial state included). ``disturbance(t)`` → (R, 2) or
    (B, R, 2) is added to the actions after the policies (after their own clipping);
    ``hook(view, sim)`` runs after every step (e.g. to record controller internals).
    The scenario's sensor noise and action delay apply (formation_env.sensor_noise): the
    policies read the noisy view, the followers' commands act late; the record is the truth."""
    if leader.role != "leader" or followers.role != "followers":
        raise ValueError(
            f"rollout: {leader.name!r} must be a leader policy and {followers.name!r} a "
            "follower policy"
        )
    sim = BatchSim(
        scenario,
        batch_size=batch_size,
        seed=seed,
        action_types=[leader.action_type] + [followers.action_type] * scenario.num_followers,
    )
    noise = scenario.sensor_noise
    sensors = None
    if noise.active:
        sensors = Sensing(sim, noise, None if seed is None else sensor_seed(seed))
    delay = DelayLine(scenario.actuation_delay, (batch_size, scenario.num_followers, 2))

    def look() -> tuple[FormationView, FormationView]:
        """(what the policies read, the truth)."""
        truth = formation_view(sim)
        return (truth if sensors is None else sensors.view(truth.motion)), truth

    view, truth = look()
    leader.reset(view)
    followers.reset(view)
    steps = scenario.max_steps if steps is None else steps
    rows: dict[str, list[np.ndarray]] = {k: [] for k in Trajectory.__dataclass_fields__}
    actions = np.zeros((batch_size, scenario.num_robots, 2))

    def record() -> None:
        rows["time"].append(truth.time[0])
        # copies: the view's fields are views into its whole measurement buffers
        rows["position"].append(np.array(truth.position))
        rows["heading"].append(np.array(truth.heading))
        rows["look_ahead"].append(np.array(truth.look_ahead))
        rows["desired"].append(sim.desired_points())
        rows["distance"].append(np.array(truth.distance))
        rows["bearing"].append(np.array(truth.bearing))
        rows["procrustes"].append(sim.shape_distortion())
        rows["actions"].append(actions.copy())

    record()
    for k in range(1, steps + 1):
        actions[:, :1] = leader.act(view)
        actions[:, 1:] = delay.push(followers.act(view))
        if disturbance is not None:
            actions += disturbance(float(view.time[0]))
        sim.step(actions)
        view, truth = look()
        if hook is not None:
            hook(view, sim)
        if k % record_every == 0 or k == steps:
            record()
        if progress is not None:
            progress(1)
    return Trajectory(
        **{k: np.array(v) for k, v in rows.items() if k not in ("diverged", "extras")},
        diverged=sim.diverged.copy(),
    )
