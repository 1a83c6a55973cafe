"""SB3 callbacks: held-out evaluation that keeps ``best_model.zip``, and periodic checkpoints.

Both save through :func:`agents.save`, so every saved model carries its environment options and
its VecNormalize observation statistics (``NAME.policy.json``, ``NAME.normalization.npz``) and
loads with :func:`agents.load`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

import agents
from agents.policy import LearnedPolicy, Normalization
from formation_env.presets import get as get_scenario
from train.evaluate import run_episodes, summarize


def normalization_of(model: Any) -> Normalization | None:
    """The VecNormalize observation statistics of the model's env, if it normalises."""
    from stable_baselines3.common.vec_env import VecNormalize

    env = model.get_env()
    while env is not None and not isinstance(env, VecNormalize):
        env = getattr(env, "venv", None)
    if env is None or not env.norm_obs:
        return None
    return Normalization(
        env.obs_rms.mean.copy(), env.obs_rms.var.copy(), float(env.clip_obs), float(env.epsilon)
    )


def save_model(model: Any, path: Path, metadata: dict[str, Any]) -> Path:
    return agents.save(model, path, metadata, normalization_of(model))


class HeldOutEvaluation(BaseCallback):
    """Every ``eval_freq`` timesteps: evaluate the deterministic policy on ``scenario``
    (``episodes`` episodes, fixed ``seed``), append to ``evaluations.json`` and keep the model
    with the lowest mean time-averaged Procrustes distance as ``best_model.zip``."""

    def __init__(
        self,
        out: Path,
        metadata: dict[str, Any],
        scenario: str,
        episodes: int,
        seed: int,
        eval_freq: int,
    ) -> None:
        super().__init__()
        self.out, self.metadata = Path(out), metadata
        self.scenario, self.episodes, self.seed, self.eval_freq = (
            scenario,
            episodes,
            seed,
            eval_freq,
        )
        self.history_file = self.out / "evaluations.json"
        self.history: list[dict[str, Any]] = (
            json.loads(self.history_file.read_text()) if self.history_file.exists() else []
        )
        self.best = min((h["procrustes_mean"] for h in self.history), default=float("inf"))
        self._next = 0

    def _on_training_start(self) -> None:
        done = self.history[-1]["timesteps"] if self.history else -1
        self._next = max(self.num_timesteps, done + 1)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self.evaluate()
            self._next = self.num_timesteps + self.eval_freq
        return True

    def evaluate(self) -> dict[str, Any]:
        policy = LearnedPolicy(self.model, self.metadata, normalization_of(self.model))
        metrics = run_episodes(policy, get_scenario(self.scenario), self.episodes, self.seed)
        table = summarize(metrics)["all"]
        returns = [episode["r"] for episode in self.model.ep_info_buffer or []]
        record = {
            "timesteps": int(self.num_timesteps),
            "procrustes_mean": table["procrustes_mean"]["mean"],
            "broken": table["broken"]["mean"],
            "reward": table["reward"]["mean"],
            "train_episode_return": float(sum(returns) / len(returns)) if returns else None,
        }
        self.history.append(record)
        self.history_file.write_text(json.dumps(self.history, indent=2))
        for key in ("procrustes_mean", "broken", "reward"):
            self.logger.record(f"held_out/{key}", record[key])
        if record["procrustes_mean"] < self.best:
            self.best = record["procrustes_mean"]
            save_model(self.model, self.out / "best_model.zip", self.metadata)
        return record


class Checkpoints(BaseCallback):
    """Every ``freq`` timesteps: ``checkpoints/model_<timesteps>.zip`` (+ sidecars)."""

    def __init__(self, out: Path, metadata: dict[str, Any], freq: int) -> None:
        super().__init__()
        self.folder, self.metadata, self.freq = Path(out) / "checkpoints", metadata, freq
        self._next = 0

    def _on_training_start(self) -> None:
        self._next = self.num_timesteps + self.freq

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            save_model(self.model, self.folder / f"model_{self.num_timesteps}.zip", self.metadata)
            self._next = self.num_timesteps + self.freq
        return True


class WallClockLimit(BaseCallback):
    """Stops training once ``minutes`` of wall-clock time have passed since it started."""

    def __init__(self, minutes: float) -> None:
        super().__init__()
        self.seconds = 60.0 * minutes
        self._start = 0.0

    def _on_training_start(self) -> None:
        self._start = time.perf_counter()

    def _on_step(self) -> bool:
        return time.perf_counter() - self._start < self.seconds
