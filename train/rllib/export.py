"""The trained RLlib module's actor as a follower that :func:`agents.load` and ``formation
evaluate`` accept: ``NAME.npz`` (the MLP, :mod:`agents.exported`) + ``NAME.policy.json``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from torch import nn

from agents.exported import MLPModel


def actor_mlp(module: Any) -> MLPModel:
    """The actor of a :class:`train.rllib.module.FollowerPPOModule` as numpy arrays."""
    linear = [layer for layer in module.actor if isinstance(layer, nn.Linear)]
    weights = [layer.weight.detach().cpu().numpy().copy() for layer in linear]
    biases = [layer.bias.detach().cpu().numpy().copy() for layer in linear]
    return MLPModel(weights, biases, module.log_std.detach().cpu().numpy().copy())


def export(module: Any, path: str | Path, metadata: dict[str, Any]) -> Path:
    """Write ``path`` (.npz) and its ``.policy.json`` sidecar; returns the .npz path."""
    path = Path(path).with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    actor_mlp(module).save(path)
    sidecar = path.with_suffix(".policy.json")
    sidecar.write_text(json.dumps({**metadata, "normalize_observations": False}, indent=2))
    return path
