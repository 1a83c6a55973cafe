"""The training progress bar: SB3's own bar counts to the requested total, but on-policy
algorithms run whole rollouts (n_steps × n_envs) and off-policy ones whole collection rounds,
so it overshot (``65,536/50,000``). This one's total is the number of timesteps the run will
really take, and it says what happens outside the learning loop."""

from __future__ import annotations

import math
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback


def planned_timesteps(model: Any, remaining: int) -> int:
    """The timesteps ``model.learn(remaining)`` runs: ``remaining`` rounded up to whole
    rollouts (PPO: n_steps × n_envs) or collection rounds (SAC/TD3: train_freq × n_envs)."""
    if remaining <= 0:
        return 0
    if hasattr(model, "n_steps"):
        chunk = model.n_steps * model.n_envs
    else:
        frequency = getattr(getattr(model, "train_freq", None), "frequency", 1)
        chunk = max(1, int(frequency)) * model.n_envs
    return math.ceil(remaining / chunk) * chunk


class ProgressBar(BaseCallback):
    """A tqdm bar over :func:`planned_timesteps` (it closes early if another callback stops
    the run, e.g. the wall-clock limit)."""

    def __init__(self, total: int, description: str = "train") -> None:
        super().__init__()
        self.total, self.description = int(total), description
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.start = int(self.model.num_timesteps)
        self.bar = tqdm(total=self.total, unit="step", unit_scale=True, desc=self.description)

    def _on_step(self) -> bool:
        done = min(int(self.model.num_timesteps) - self.start, self.total)
        self.bar.update(done - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
