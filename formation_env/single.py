"""Gymnasium face: ONE learning follower; the leader and the other followers are scripted."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from formation_env.episode import FormationEpisodes, follower_infos, real_actions, resolve
from formation_env.face_order import warn_step_after_end
from formation_env.face_render import FaceRendering
from formation_env.scenario import Scenario


class FollowerEnv(gym.Env):
    """``gymnasium.make("formation_env/Follower-v0", scenario=..., follower=0)``.

    ## Description
    The formation of :class:`formation_env.pettingzoo_env.FormationParallelEnv`, seen by one
    follower
    (``follower``, index into the followers); the leader runs the scenario's ``leader_policy``
    and the other followers the baseline named ``teammates`` (default ``lpsi_io``, or
    ``lpsi_kinematic`` on the kinematic plant).

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: normalised wheel torques (``action_type="torque"``) or
    normalised (v, ω) commands (``"unicycle"``); finite values beyond are clipped, NaN/inf raise.

    ## Observation Space
    ``Box(-1e6, 1e6, (n,), float32)``: the follower observation whose table is in
    :class:`formation_env.pettingzoo_env.FormationParallelEnv` (19 entries, +3 with
    ``slip_signals``, +1 with ``true_mu``, +2 with ``residual``, +1 with ``estimated_mu``;
    declared in
    ``formation_env.observation_spec``).

    ## Rewards
    −w_p·d_P − w_l·|e_l| − w_ψ·|e_ψ| − w_u·‖u‖² of this follower (``info["reward_<term>"]``).

    ## Starting State
    The scenario's initial poses (randomised per reset where the scenario says so).

    ## Episode End
    Truncation at the scenario's episode length; termination when the formation is broken, on
    collision or on divergence (``info["termination"]``: an int code, names in
    ``formation_env.TERMINATION_NAMES``). A ``step`` after the end simulates nothing: it warns
    once and returns the last observation, reward 0.0, the same terminated/truncated flags
    and the last info; a ``step`` before ``reset`` raises ``ResetNeeded``.

    ## Arguments
    ``scenario`` (preset name, file or Scenario), ``follower`` (index into the followers),
    ``teammates`` (the other followers' baseline), ``render_mode``, and the overrides of
    ``parallel_env``: Scenario fields and the EnvConfig fields ``action_type``, ``reward``,
    ``team_reward``, ``slip_signals``, ``true_mu``, ``estimated_mu`` (``mu_estimate``: the
    old name of ``true_mu``), ``observation_noise``,
    ``observation_delay``, ``action_delay``, ``leader_policy``, ``residual``,
    ``residual_scale``, ``extra_observations``, ``extra_rewards``, and ``max_cycles`` (the
    episode length in env steps, applied after the other overrides) (see
    :class:`formation_env.pettingzoo_env.FormationParallelEnv`). Unknown names raise
    ``UnknownOptionError`` (a ``TypeError`` and a ``ValueError``).

    ## Version History
    - v0: initial version. Since 0.2: ``info["termination"]`` is an int code (it was a name or
      None).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(
        self,
        scenario: str | Scenario = "paper_b_mu03",
        follower: int = 0,
        teammates: str | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        self.scenario, config = resolve(scenario, overrides)
        if not 0 <= follower < self.scenario.num_followers:
            raise ValueError(
                f"follower = {follower!r} is outside [0, {self.scenario.num_followers})"
            )
        if teammates is None:
            teammates = "lpsi_kinematic" if self.scenario.plant == "kinematic" else "lpsi_io"
        self.follower = follower
        self.render_mode = render_mode
        self.episodes = FormationEpisodes(
            self.scenario, 1, config, learners=[follower], teammates=teammates
        )
        n = self.episodes.observation_size
        self.observation_space = spaces.Box(-1e6, 1e6, (n,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._rendering = FaceRendering(self.scenario, render_mode)
        self._last: tuple | None = None  # the result of the step that ended the episode
        self._has_reset = self._last_warned = False

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            seed = int(self.np_random.integers(2**31))  # Gymnasium's seeding owns the stream
        self._seeded = True
        observations = self.episodes.reset(seed=seed)
        self._rendering.reset()
        self._last, self._has_reset, self._last_warned = None, True, False
        return observations[0, 0], follower_infos(self.episodes.reset_info())[0]

    def step(self, action: np.ndarray):
        if not self._has_reset:
            raise ResetNeeded("reset() needs to be called before step()")
        if self._last is not None:
            return self._step_after_end()
        action = real_actions(action, "the follower")
        if action.shape != (2,):
            raise ValueError(f"action has shape {action.shape}; expected (2,)")
        result = self.episodes.step(action[None, None, :])
        info = follower_infos(result.info)[0]
        terminated = bool(result.terminated[0])
        truncated = bool(result.truncated[0]) and not terminated
        if self.render_mode == "human":
            self.render()
        outcome = (result.observations[0, 0], float(result.rewards[0, 0]), terminated, truncated,
                   info)  # fmt: skip
        if terminated or truncated:  # kept apart from the info wrappers may write into
            self._last = (*outcome[:4], dict(info))
        return outcome

    def _step_after_end(self):
        observation, _, terminated, truncated, info = self._last
        if not self._last_warned:
            warn_step_after_end(
                "terminated" if terminated else "truncated",
                "the last observation, reward 0.0 and the same terminated/truncated flags",
            )
        self._last_warned = True
        return observation, 0.0, terminated, truncated, dict(info)  # wrappers write into infos

    def render(self) -> np.ndarray | None:
        return self._rendering.render(self.episodes.sim)

    def close(self) -> None:
        self._rendering.close()
