"""Stable-Baselines3 face: one VecEnv of B formations × F followers = B·F slots, backed by ONE
BatchSim (parameter sharing: every slot is one follower of one formation).

Slot k is follower k % F of formation k // F. When a formation's episode ends, all its slots
report ``done``, each with ``info["terminal_observation"]`` (the observation the episode ended
on) and ``info["TimeLimit.truncated"]`` (True when it ended by the time limit and not by a
termination), exactly as SB3 documents; that formation alone is reset and its slots return the
first observation of the next episode. ``seed()`` seeds the next reset (SB3's ``PPO(seed=…)``
relies on it).

Slot infos are kept small (``procrustes``, ``termination`` and SB3's keys): at 4096 formations
a dict of reward terms per slot would cost more than the physics. The batched step info —
reward terms per (formation, follower), distance and bearing errors, d_P, termination reasons —
is ``venv.last_info`` after every step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from formation_env.episode import (
    EnvConfig,
    FormationEpisodes,
    check_formations,
    real_actions,
    resolve,
)
from formation_env.scenario import Scenario


class FormationVecEnv(VecEnv):
    """See the module docstring; built by :func:`make_vec_env`."""

    def __init__(self, scenario: Scenario, num_formations: int, config: EnvConfig) -> None:
        self.scenario = scenario
        self.episodes = FormationEpisodes(scenario, num_formations, config)
        self.num_formations = num_formations
        self.followers = self.episodes.num_followers
        n = self.episodes.observation_size
        self.render_mode = None  # read by VecEnv.__init__ through get_attr
        super().__init__(
            num_formations * self.followers,
            spaces.Box(-1e6, 1e6, (n,), np.float32),
            spaces.Box(-1.0, 1.0, (2,), np.float32),
        )
        self._actions: np.ndarray | None = None
        self.last_info: dict[str, Any] = {}

    # --- VecEnv API -----------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        observations = self.episodes.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return observations.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        actions = real_actions(actions, "the VecEnv's slots")
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions shape {actions.shape} != ({self.num_envs}, 2)")
        self._actions = actions.reshape(self.num_formations, self.followers, 2)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        result = self.episodes.step(self._actions)
        self._actions = None
        observations = result.observations.copy()
        done = result.terminated | result.truncated
        info = result.info
        self.last_info = info  # batched arrays, reward terms included (see the docstring)
        # One small dict per slot (SB3 wants a list): Python scalars made once with tolist().
        procrustes = np.repeat(info["procrustes"], self.followers).tolist()
        termination = np.repeat(info["termination"], self.followers).tolist()
        infos = [
            {"procrustes": p, "termination": t}
            for p, t in zip(procrustes, termination, strict=True)
        ]
        if done.any():
            time_limit = result.truncated & ~result.terminated
            for b in np.flatnonzero(done):
                for j in range(self.followers):
                    slot = infos[b * self.followers + j]
                    slot["terminal_observation"] = observations[b, j].copy()
                    slot["TimeLimit.truncated"] = bool(time_limit[b])
            fresh = self.episodes.reset(mask=done)
            observations[done] = fresh[done]
        rewards = result.rewards.reshape(-1).astype(np.float32)
        dones = np.repeat(done, self.followers)
        return observations.reshape(self.num_envs, -1), rewards, dones, infos

    def close(self) -> None:
        pass

    # The slots share one simulator: attributes and methods are those of the shared
    # FormationEpisodes object, reported once per requested slot.
    def _indices(self, indices: None | int | Sequence[int]) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        target = self if attr_name == "render_mode" else self.episodes
        return [getattr(target, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        self._indices(indices)
        setattr(self.episodes, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        method = getattr(self.episodes, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> list[np.ndarray]:
        raise NotImplementedError("render a formation with formation_env.render.Renderer")


def make_vec_env(
    scenario: str | Scenario = "random",
    num_formations: int = 8,
    seed: int | None = None,
    **overrides: Any,
) -> FormationVecEnv:
    """An SB3 VecEnv of ``num_formations`` formations (B·F slots); overrides as for
    ``parallel_env`` (Scenario fields and EnvConfig fields)."""
    check_formations(num_formations)
    resolved, config = resolve(scenario, overrides)
    venv = FormationVecEnv(resolved, int(num_formations), config)
    if seed is not None:
        venv.seed(seed)
    return venv
