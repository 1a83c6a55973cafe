"""Gymnasium ``VectorEnv`` face: B formations × F followers = B·F slots of ONE BatchSim, for
single-agent learners that share one follower policy (RLlib's ``SingleAgentEnvRunner``, any
Gymnasium vector loop). Slot k is follower k % F of formation k // F, as in the SB3 VecEnv.

Autoreset follows Gymnasium's ``NEXT_STEP`` mode (what RLlib's runners expect): when a
formation's episode ends, all its slots report ``terminated``/``truncated`` with the observation
the episode ended on; on the NEXT ``step`` their actions are ignored, the formation starts a new
episode and its slots return the first observation with reward 0 and no end flags. (The other
formations step as usual in that call; the finished one is stepped once more and then reset,
which overwrites the extra step.)

With ``global_state=True`` each slot's observation is its own observation (n entries) followed
by the formation's global state: every learner's observation, in follower order (F·n entries),
then the parallel env's ``state()`` (every robot's plant state, leader first, SI units) — what
a centralised critic (MAPPO) reads; the actor must read only the first n entries
(``local_size``). Infos are empty dicts (the batched step info is ``last_info``): per-slot info
traffic would cost more than the physics at thousands of slots.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from formation_env.episode import (
    OBSERVATION_LIMIT,
    EnvConfig,
    FormationEpisodes,
    check_formations,
    resolve,
)
from formation_env.scenario import Scenario

# Gymnasium 1.0 has one autoreset mode, NEXT_STEP, and no name for it (1.1 added the choice).
AUTORESET = (
    {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}
    if hasattr(gym.vector, "AutoresetMode")
    else {}
)


class FormationSlotVectorEnv(gym.vector.VectorEnv):
    """See the module docstring; built by :func:`make_slot_vector_env`."""

    metadata = {"render_modes": [], **AUTORESET}

    def __init__(
        self,
        scenario: Scenario,
        num_formations: int,
        config: EnvConfig,
        global_state: bool = False,
    ) -> None:
        self.scenario = scenario
        self.episodes = FormationEpisodes(scenario, num_formations, config)
        self.num_formations = num_formations
        self.followers = self.episodes.num_followers
        self.local_size = self.episodes.observation_size
        self.global_state = bool(global_state)
        self.state_size = self.episodes.sim.state[0].size if self.global_state else 0
        size = self.local_size * (1 + self.followers if self.global_state else 1) + self.state_size
        self.num_envs = num_formations * self.followers
        self.single_observation_space = spaces.Box(
            -OBSERVATION_LIMIT, OBSERVATION_LIMIT, (size,), np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._pending = np.zeros(num_formations, dtype=bool)  # ended last step: reset now
        self.last_info: dict[str, Any] = {}

    def _slots(self, observations: np.ndarray) -> np.ndarray:
        """(B, F, n) → (B·F, size) float32, with the formation's global state when asked."""
        observations = np.asarray(observations, dtype=np.float32)
        if self.global_state:
            state = self.episodes.sim.state.reshape(self.num_formations, -1)
            state = np.clip(state, -OBSERVATION_LIMIT, OBSERVATION_LIMIT).astype(np.float32)
            shared = np.concatenate([observations.reshape(self.num_formations, -1), state], -1)
            shared = np.broadcast_to(
                shared[:, None, :], (self.num_formations, self.followers, shared.shape[-1])
            )
            observations = np.concatenate([observations, shared], axis=-1)
        return observations.reshape(self.num_envs, -1)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if options:
            raise TypeError(f"FormationSlotVectorEnv.reset: options are not supported ({options})")
        observations = self.episodes.reset(seed=seed)
        self._pending[:] = False
        return self._slots(observations), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions shape {actions.shape} != ({self.num_envs}, 2)")
        actions = actions.reshape(self.num_formations, self.followers, 2)
        pending = self._pending.copy()
        if pending.any():  # their actions were computed on a final observation: ignored
            actions = actions.copy()
            actions[pending] = 0.0
        result = self.episodes.step(actions)
        self.last_info = result.info
        observations = result.observations
        rewards = result.rewards.astype(np.float32)
        terminated, truncated = result.terminated.copy(), result.truncated.copy()
        if pending.any():
            observations = observations.copy()
            observations[pending] = self.episodes.reset(mask=pending)[pending]
            rewards[pending] = 0.0
            terminated[pending] = False
            truncated[pending] = False
        truncated &= ~terminated
        self._pending = terminated | truncated
        f = self.followers
        return (
            self._slots(observations),
            rewards.reshape(-1),
            np.repeat(terminated, f),
            np.repeat(truncated, f),
            {},
        )

    def close_extras(self, **kwargs: Any) -> None:
        pass


def make_slot_vector_env(
    scenario: str | Scenario = "random",
    num_formations: int = 8,
    global_state: bool = False,
    **overrides: Any,
) -> FormationSlotVectorEnv:
    """A Gymnasium VectorEnv of ``num_formations`` formations (B·F slots), seeded by its
    ``reset(seed=…)``; overrides as for ``parallel_env`` (Scenario and EnvConfig fields)."""
    check_formations(num_formations)
    resolved, config = resolve(scenario, overrides)
    return FormationSlotVectorEnv(resolved, int(num_formations), config, global_state)
