"""The follower network for RLlib's PPO: a Gaussian actor that reads the slot's own
observation and a value critic that reads either the same (IPPO) or the slot's own observation
followed by the formation's global state (MAPPO, a centralised critic;
:mod:`formation_env.slot_vector` builds that observation with ``global_state=True``).

The actor is a tanh MLP to the action mean plus a state-independent log standard deviation
(SB3's default for PPO), so that the exported follower (:mod:`train.rllib.export`) is a plain
MLP that numpy evaluates without torch or ray.
"""

from __future__ import annotations

from typing import Any

import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis.value_function_api import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from torch import nn


def mlp(inputs: int, hidden: list[int], outputs: int) -> nn.Sequential:
    """Linear → tanh → … → Linear."""
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(inputs, width), nn.Tanh()]
        inputs = width
    layers.append(nn.Linear(inputs, outputs))
    return nn.Sequential(*layers)


class FollowerPPOModule(TorchRLModule, ValueFunctionAPI):
    """``model_config``: ``actor_inputs`` (n, the slot's own observation size),
    ``centralised_critic`` (bool), ``hidden`` (list of widths, default [64, 64]),
    ``log_std_init`` (default 0)."""

    def setup(self) -> None:
        config = self.model_config
        size = int(self.observation_space.shape[0])
        self.actor_inputs = int(config.get("actor_inputs", size))
        if not 0 < self.actor_inputs <= size:
            raise ValueError(
                f"model_config.actor_inputs = {self.actor_inputs} must be in [1, {size}]"
            )
        self.centralised_critic = bool(config.get("centralised_critic", False))
        hidden = [int(w) for w in config.get("hidden", [64, 64])]
        actions = int(self.action_space.shape[0])
        self.actor = mlp(self.actor_inputs, hidden, actions)
        self.log_std = nn.Parameter(torch.full((actions,), float(config.get("log_std_init", 0.0))))
        critic_inputs = size if self.centralised_critic else self.actor_inputs
        self.critic = mlp(critic_inputs, hidden, 1)

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        mean = self.actor(batch[Columns.OBS][..., : self.actor_inputs])
        log_std = self.log_std.expand_as(mean)
        return {Columns.ACTION_DIST_INPUTS: torch.cat([mean, log_std], dim=-1)}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        observations = batch[Columns.OBS]
        if not self.centralised_critic:
            observations = observations[..., : self.actor_inputs]
        return self.critic(observations).squeeze(-1)
