"""What a trained follower's sidecar records of the env it was trained in (SB3 and RLlib
runs alike); no RL library imported."""

from __future__ import annotations

from typing import Any


def env_metadata(algo: str, episodes: Any, config: Any) -> dict[str, Any]:
    """The env options a follower is trained with, as its sidecar records them (SB3 and RLlib
    runs alike; ``config`` has ``scenario``, ``eval_seed`` and ``env``)."""
    return {
        "algo": algo,
        "action_type": episodes.action_type,
        "slip_signals": episodes.config.slip_signals,
        "true_mu": episodes.config.true_mu,
        "estimated_mu": episodes.config.estimated_mu,
        "residual": episodes.config.residual,
        "residual_scale": episodes.config.residual_scale,
        "observation_size": episodes.observation_size,
        "observation_fields": [f.name for f in episodes.fields],
        "scenario": config.scenario,
        "eval_seed": config.eval_seed,  # the episodes the best checkpoint was selected on
        "env": dict(config.env),
    }
