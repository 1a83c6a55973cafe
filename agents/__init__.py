"""Learned follower policies behind the baselines' Policy protocol.

>>> import agents
>>> policy = agents.load("runs/ppo/best_model.zip")          # doctest: +SKIP
>>> policy = agents.resolve("lpsi_io")                       # a baseline, by name

A saved model ``NAME.zip`` (Stable-Baselines3) travels with two sidecar files written by
:func:`save`: ``NAME.policy.json`` (the algorithm and the environment options it was trained
with) and ``NAME.normalization.npz`` (its ``VecNormalize`` observation statistics, if any).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from agents.policy import LearnedPolicy, Normalization
from baselines.base import Policy

ALGORITHMS = ("ppo", "sac", "td3")


def _sidecars(path: Path) -> tuple[Path, Path]:
    stem = path.with_suffix("")
    return stem.with_suffix(".policy.json"), stem.with_suffix(".normalization.npz")


def algorithm_class(name: str) -> Any:
    """The SB3 class of ``name`` (ppo, sac, td3)."""
    import stable_baselines3 as sb3

    classes = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}
    if name not in classes:
        raise ValueError(f"unknown algorithm {name!r}; valid: {list(ALGORITHMS)}")
    return classes[name]


def save(
    model: Any,
    path: str | Path,
    metadata: dict[str, Any],
    normalization: Normalization | None = None,
) -> Path:
    """Write ``path`` (.zip) and its sidecars; returns the .zip path."""
    path = Path(path).with_suffix(".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    info, stats = _sidecars(path)
    info.write_text(json.dumps(metadata, indent=2))
    if normalization is not None:
        normalization.save(stats)
    elif stats.exists():
        stats.unlink()
    return path


def load(path: str | Path, deterministic: bool = True) -> LearnedPolicy:
    """A :class:`LearnedPolicy` from a model saved by :func:`save` (CPU)."""
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_suffix(".zip")
    info, stats = _sidecars(path)
    if not path.exists():
        raise FileNotFoundError(f"no saved model at {path}")
    if not info.exists():
        raise FileNotFoundError(f"{path} has no {info.name} beside it (written by agents.save)")
    metadata = json.loads(info.read_text())
    model = algorithm_class(metadata["algo"]).load(path, device="cpu")
    normalization = Normalization.load(stats) if stats.exists() else None
    return LearnedPolicy(model, metadata, normalization, deterministic)


def resolve(name: str) -> Policy:
    """A follower policy by baseline name, or a saved model by its path (ends in .zip)."""
    if name.endswith(".zip"):
        return load(name)
    import baselines

    return baselines.make(name)


__all__ = [
    "ALGORITHMS",
    "LearnedPolicy",
    "Normalization",
    "algorithm_class",
    "load",
    "resolve",
    "save",
]
