"""A residual policy starts exactly at its baseline.

SB3 initialises the layer that outputs the action mean orthogonally with gain 0.01, so a fresh
policy's deterministic action is small but not zero: a residual follower then starts slightly
off its baseline (measured: −0.2187 against the baseline's −0.2153 reward per step on seeded
`random` episodes over `lpsi_kinematic`). Zeroing that layer's weights and bias makes the mean
action exactly 0 — the residual follower IS its baseline at step 0 — while the layers below keep
their random initialisation, so gradients still flow (the output layer's gradient does not
depend on its own weights). docs/training.md ("Residual learning") has the measurements.
"""

from __future__ import annotations

from typing import Any


def mean_action_layer(model: Any) -> Any:
    """The ``torch.nn.Linear`` producing the action mean (PPO: ``action_net``; SAC: the
    actor's ``mu``; TD3: the last Linear of the actor's ``mu`` before its tanh)."""
    import torch

    policy = model.policy
    if hasattr(policy, "action_net"):
        return policy.action_net
    mu = policy.actor.mu
    if isinstance(mu, torch.nn.Linear):
        return mu
    return [layer for layer in mu if isinstance(layer, torch.nn.Linear)][-1]


def start_at_baseline(model: Any) -> None:
    """Zero the action-mean layer: the deterministic residual action is exactly 0."""
    import torch

    layer = mean_action_layer(model)
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
    if hasattr(model, "actor_target"):  # SAC/TD3 keep a target copy of the actor
        model.actor_target.load_state_dict(model.actor.state_dict())
