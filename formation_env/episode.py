"""Batched episodes: what every RL face (PettingZoo, Gymnasium, SB3 VecEnv) shares.

:class:`FormationEpisodes` owns ONE BatchSim of B formations, the scripted leader (a baseline
resolved by name, lazily), the observation noise/delay and the reward and episode-end rules.
It speaks arrays: ``reset(seed, mask) → obs (B, F, n)`` and ``step(actions (B, F, 2)) →
StepResult``. The faces turn these into dicts or vectors and decide about auto-reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from formation_env import reward as reward_module
from formation_env.observe import FormationView, follower_observations, formation_view
from formation_env.observe import observation_fields as _fields
from formation_env.scenario import Scenario
from formation_env.sim import BatchSim

ACTION_TYPES = ("torque", "unicycle")
TERMINATIONS = ("diverged", "collision", "formation_broken")
OBSERVATION_LIMIT = 1e6
"""Observations are clipped to ±this so that they are always finite (documented)."""


@dataclass(frozen=True)
class EnvConfig:
    """Options of the RL faces (everything that is not the scenario itself)."""

    action_type: str | None = None
    """"torque" (normalised wheel torques) or "unicycle" (normalised (v, ω) commands tracked
    by the inner PI loop); None: "unicycle" on the kinematic plant, "torque" otherwise."""
    reward: reward_module.RewardWeights = field(default_factory=reward_module.RewardWeights)
    team_reward: bool = False
    """Every follower gets the mean of the followers' rewards."""
    slip_signals: bool = False
    """Append the slip ratios and slip angle to the observation."""
    mu_estimate: bool = False
    """Append μ under the robot to the observation."""
    observation_noise: float = 0.0
    """Std of Gaussian noise added to every observation entry (seeded by reset)."""
    observation_delay: int = 0
    """Observations are this many control steps old."""
    leader_policy: str | None = None
    """Baseline driving the leader; None: the scenario's ``leader_policy``."""
    residual: str | None = None
    """Residual learning: the learners' actions are ADDED to this follower baseline's action
    (``action_scale`` × action + the baseline's torque or command); the action type is the
    baseline's, and the baseline's normalised action is appended to the observation. The
    baseline acts once per observed view (again for the whole batch on a partial reset: use
    a stateless law such as lpsi_io). None: the actions alone drive the followers."""
    residual_scale: float = 1.0
    """With ``residual``: the learner's action is scaled by this (in (0, 1]) before it is
    added, bounding how far the learner can move away from the baseline."""
    action_delay: int = 0
    """Actuation delay: the learners' commands reach the plant this many control steps late
    (the delay line starts filled with the first command of the episode)."""

    def __post_init__(self) -> None:
        if self.action_type is not None and self.action_type not in ACTION_TYPES:
            raise ValueError(
                f"EnvConfig.action_type = {self.action_type!r} is not one of {list(ACTION_TYPES)}"
            )
        if isinstance(self.reward, dict):
            object.__setattr__(self, "reward", reward_module.RewardWeights(**self.reward))
        if not (math.isfinite(self.observation_noise) and self.observation_noise >= 0):
            raise ValueError(
                f"EnvConfig.observation_noise = {self.observation_noise!r} is outside [0, inf)"
            )
        if not (math.isfinite(self.residual_scale) and 0.0 < self.residual_scale <= 1.0):
            raise ValueError(
                f"EnvConfig.residual_scale = {self.residual_scale!r} is outside (0, 1]"
            )
        for name in ("observation_delay", "action_delay"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 0 <= value <= 1000):
                raise ValueError(f"EnvConfig.{name} = {value!r} is outside [0, 1000]")


CONFIG_FIELDS = tuple(f.name for f in fields(EnvConfig))


def split_overrides(overrides: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Keyword overrides → (scenario fields, EnvConfig fields); unknown names raise listing
    the valid ones."""
    scenario_fields = {f.name for f in fields(Scenario)}
    unknown = sorted(set(overrides) - scenario_fields - set(CONFIG_FIELDS))
    if unknown:
        raise ValueError(
            f"unknown option(s) {unknown}; valid scenario fields: {sorted(scenario_fields)}; "
            f"valid env options: {sorted(CONFIG_FIELDS)}"
        )
    config = {k: v for k, v in overrides.items() if k in CONFIG_FIELDS}
    return {k: v for k, v in overrides.items() if k not in config}, config


def action_scale(robot: Any, action_type: str) -> np.ndarray:
    """(2,) what a normalised action of ``action_type`` is multiplied by: (τ_max, τ_max) N·m
    for "torque", (v_max m/s, ω_max rad/s) for "unicycle"."""
    if action_type == "torque":
        return np.array([robot.torque_max, robot.torque_max])
    return np.array([robot.speed_max, robot.turn_rate_max])


def finite_observations(observations: np.ndarray) -> np.ndarray:
    """float32 observations with NaN → 0 and every entry clipped to ±OBSERVATION_LIMIT."""
    return np.clip(np.nan_to_num(observations), -OBSERVATION_LIMIT, OBSERVATION_LIMIT).astype(
        np.float32
    )


class StepResult(NamedTuple):
    observations: np.ndarray  # (B, F, n) float32
    rewards: np.ndarray  # (B, F)
    terminated: np.ndarray  # (B,) bool
    truncated: np.ndarray  # (B,) bool
    info: dict[str, Any]  # batched: procrustes (B,), distance_error, bearing_error (B, F),
    # reward_terms {term: (B, F)}, termination (list of B reasons or None), time (B,)


class FormationEpisodes:
    """B formations with a scripted leader, stepped by the followers' normalised actions."""

    def __init__(
        self,
        scenario: Scenario,
        batch_size: int = 1,
        config: EnvConfig | None = None,
        learners: list[int] | None = None,
        teammates: str | None = None,
    ) -> None:
        """``learners``: the follower indices the caller's actions drive (default: all); the
        other followers are driven by the baseline named ``teammates``."""
        import baselines  # lazy: the core never imports the controllers at import time

        self.scenario = scenario
        self.config = config or EnvConfig()
        kinematic = scenario.plant == "kinematic"
        self.residual = None
        if self.config.residual is not None:
            self.residual = baselines.make(self.config.residual)
            self.residual.check_plant(scenario.plant)
            wanted = self.config.action_type
            if wanted is not None and wanted != self.residual.action_type:
                raise ValueError(
                    f"EnvConfig.action_type = {wanted!r} differs from the residual baseline "
                    f"{self.config.residual!r}'s action type {self.residual.action_type!r}"
                )
        default_type = "unicycle" if kinematic else "torque"
        if self.residual is not None:
            default_type = self.residual.action_type
        self.action_type = self.config.action_type or default_type
        if kinematic and self.action_type == "torque":
            raise ValueError(
                "action_type 'torque' needs a dynamic plant; the kinematic plant takes only "
                "'unicycle' actions"
            )
        leader_name = self.config.leader_policy or scenario.leader_policy
        self.leader = baselines.make(leader_name, scenario=scenario)
        self.leader.check_plant(scenario.plant)
        followers = scenario.num_followers
        self.learners = np.arange(followers) if learners is None else np.asarray(learners)
        if self.learners.size == 0 or not set(self.learners.tolist()) <= set(range(followers)):
            raise ValueError(f"learners = {learners!r}: follower indices in [0, {followers})")
        self.teammates = None
        if self.learners.size < followers:
            self.teammates = baselines.make(teammates or "lpsi_io")
            self.teammates.check_plant(scenario.plant)
        types = [
            self.action_type if j in self.learners else self.teammates.action_type
            for j in range(followers)
        ]
        self.num_followers = int(self.learners.size)
        self.batch_size = batch_size
        self.sim = BatchSim(
            scenario, batch_size=batch_size, action_types=[self.leader.action_type] + types
        )
        robot = scenario.robot
        self.action_scale = action_scale(robot, self.action_type)
        self.fields = _fields(
            self.config.slip_signals, self.config.mu_estimate, self.residual is not None
        )
        self.observation_size = len(self.fields)
        self._history = np.zeros(
            (self.config.observation_delay + 1, batch_size, self.num_followers, len(self.fields)),
            dtype=np.float32,
        )
        self._noise = np.random.default_rng()
        self._commands = np.zeros((self.config.action_delay + 1, batch_size, self.num_followers, 2))
        self._fresh = np.ones(batch_size, dtype=bool)  # delay line not yet filled
        self.view: FormationView = formation_view(self.sim)

    # --- observations ---------------------------------------------------------------------
    def _measure(self) -> np.ndarray:
        obs = follower_observations(self.view, self.config.slip_signals, self.config.mu_estimate)
        obs = obs[:, self.learners]
        if self.residual is not None:  # the baseline acts once per view; its action is observed
            self._base_action = self.residual.act(self.view)[:, self.learners]
            obs = np.concatenate([obs, self._base_action / self.action_scale], axis=-1)
        if self.config.observation_noise > 0:
            obs = obs + self._noise.normal(0.0, self.config.observation_noise, obs.shape)
        return finite_observations(obs)

    def _push(self, obs: np.ndarray, reset_index: np.ndarray | None = None) -> np.ndarray:
        """Delay line: returns the observation ``observation_delay`` steps old; formations just
        reset see their reset observation until the line has filled."""
        if reset_index is not None:
            self._history[:, reset_index] = obs[reset_index]
        else:
            self._history = np.roll(self._history, -1, axis=0)
            self._history[-1] = obs
        return self._history[0].copy()

    # --- episode control ------------------------------------------------------------------
    def reset(self, seed: int | None = None, mask: np.ndarray | None = None) -> np.ndarray:
        """Reset all formations (or the masked ones); ``seed`` reseeds the scenario draws and
        the observation noise (independent streams)."""
        if seed is not None:
            sim_seed, noise_seed = np.random.SeedSequence(seed).spawn(2)
            self.sim.reset(seed=int(sim_seed.generate_state(1)[0]), mask=mask)
            self._noise = np.random.default_rng(noise_seed)
        else:
            self.sim.reset(mask=mask)
        self.view = formation_view(self.sim)
        self.leader.reset(self.view, mask)
        for policy in (self.teammates, self.residual):
            if policy is not None:
                policy.reset(self.view, mask)
        self._fresh[slice(None) if mask is None else np.asarray(mask, dtype=bool)] = True
        index = np.arange(self.batch_size) if mask is None else np.flatnonzero(mask)
        return self._push(self._measure(), reset_index=index)

    def check_actions(self, actions: np.ndarray, names: list[str] | None = None) -> np.ndarray:
        """(B, F, 2) float actions; NaN/inf raise ``ValueError`` naming the agent."""
        actions = np.asarray(actions, dtype=float)
        expected = (self.batch_size, self.num_followers, 2)
        if actions.shape != expected:
            raise ValueError(f"actions shape {actions.shape} != {expected}")
        bad = ~np.isfinite(actions).all(axis=-1)
        if bad.any():
            b, j = np.argwhere(bad)[0]
            who = names[j] if names is not None else f"follower_{j}"
            raise ValueError(
                f"non-finite action for {who} (formation {b}): {actions[b, j].tolist()}"
            )
        return actions

    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every formation one control step. ``actions`` (B, F, 2) normalised to
        [−1, 1] (finite values beyond are clipped); NaN/inf raise before any state changes."""
        actions = np.clip(self.check_actions(actions), -1.0, 1.0)
        full = np.empty((self.batch_size, self.scenario.num_robots, 2))
        full[:, :1] = self.leader.act(self.view)
        if self.teammates is not None:
            full[:, 1:] = self.teammates.act(self.view)
        full[:, 1 + self.learners] = self._delayed(self._commands_of(actions))
        self.sim.step(full)
        self.view = formation_view(self.sim)
        observations = self._push(self._measure())
        return self._outcome(observations, actions)

    def _commands_of(self, actions: np.ndarray) -> np.ndarray:
        """Physical commands (B, F_learn, 2) of normalised actions (+ the residual baseline)."""
        if self.residual is None:
            return actions * self.action_scale
        return self.config.residual_scale * actions * self.action_scale + self._base_action

    def _delayed(self, commands: np.ndarray) -> np.ndarray:
        if self.config.action_delay == 0:
            return commands
        self._commands[:, self._fresh] = commands[self._fresh]
        self._fresh[:] = False
        self._commands = np.roll(self._commands, -1, axis=0)
        self._commands[-1] = commands
        return self._commands[0]

    def _outcome(self, observations: np.ndarray, actions: np.ndarray) -> StepResult:
        s, view = self.scenario, self.view
        procrustes = self.sim.shape_distortion()
        distance_error = (view.distance - view.desired_distance)[:, self.learners]
        bearing_error = np.angle(np.exp(1j * (view.bearing - view.desired_bearing)))
        bearing_error = bearing_error[:, self.learners]
        reasons = {
            "diverged": self.sim.diverged.copy(),
            "collision": self._collisions(),
            "formation_broken": (
                procrustes > s.formation_broken_distance
                if s.formation_broken_distance is not None
                else np.zeros(self.batch_size, dtype=bool)
            ),
        }
        terminated = reasons["diverged"] | reasons["collision"] | reasons["formation_broken"]
        steps_left = np.where(terminated, np.maximum(s.max_steps - self.sim.steps, 0), 0)
        terms = reward_module.reward_terms(
            self.config.reward,
            procrustes,
            distance_error,
            bearing_error,
            actions,
            steps_left,
            s.formation_broken_distance,
        )
        rewards = reward_module.total(terms, self.config.team_reward)
        truncated = self.sim.steps >= s.max_steps
        termination: list[str | None] = [None] * self.batch_size
        for name in reversed(TERMINATIONS):  # the first in TERMINATIONS wins
            for b in np.flatnonzero(reasons[name]):
                termination[b] = name
        info = {
            "procrustes": procrustes,
            "distance_error": distance_error,
            "bearing_error": bearing_error,
            "reward_terms": terms,
            "termination": termination,
            "time": self.sim.time.copy(),
        }
        return StepResult(observations, rewards, terminated, truncated, info)

    def _collisions(self) -> np.ndarray:
        radius = self.scenario.collision_radius
        if radius is None:
            return np.zeros(self.batch_size, dtype=bool)
        points = self.view.position
        gaps = np.linalg.norm(points[:, :, None] - points[:, None, :], axis=-1)
        robots = points.shape[1]
        gaps[:, np.arange(robots), np.arange(robots)] = np.inf
        return (gaps < 2 * radius).any(axis=(1, 2))
