"""Training configuration: one dataclass, documented defaults that work, loadable from YAML.

Every field can come from ``--config file.yaml`` (top-level keys = field names); the command-line
flags override the file. ``hyperparameters`` are passed to the SB3 algorithm's constructor on top
of :data:`DEFAULT_HYPERPARAMETERS`; ``env`` holds EnvConfig options (e.g. ``residual``,
``observation_noise``, ``action_delay``) and Scenario field overrides for the training env.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ALGORITHMS = ("ppo", "sac", "td3")
RESIDUAL_STARTS = ("baseline", "random")

DEFAULT_HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    # 128 formations x 2 followers = 256 slots x 64 steps = 16,384 samples per update.
    "ppo": dict(
        n_steps=64,
        batch_size=4096,
        n_epochs=5,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        clip_range=0.2,
        ent_coef=0.0,
        policy_kwargs=dict(net_arch=[64, 64], log_std_init=-0.5),
    ),
    "sac": dict(
        learning_rate=3e-4,
        buffer_size=300_000,
        batch_size=256,
        learning_starts=5_000,
        train_freq=1,
        gradient_steps=1,
        gamma=0.99,
        policy_kwargs=dict(net_arch=[64, 64]),
    ),
    "td3": dict(
        learning_rate=3e-4,
        buffer_size=300_000,
        batch_size=256,
        learning_starts=5_000,
        gamma=0.99,
        action_noise_std=0.1,  # Gaussian exploration noise on the normalised action
        policy_kwargs=dict(net_arch=[64, 64]),
    ),
}


@dataclass
class TrainConfig:
    """What ``formation train`` does; defaults are the documented, tested ones."""

    algo: str = "ppo"
    scenario: str = "random"
    """Training scenario: a preset name or a .yaml/.json file (its randomisation is the
    training distribution)."""
    timesteps: int = 32_000_000
    """Total environment steps, counted per follower slot (SB3's num_timesteps); the default
    is where the shipped PPO run (docs/training.md) peaked, ≈ 15 min on 2 cores."""
    num_formations: int = 128
    """Formations of the one batched VecEnv (x followers = slots). Many formations amortise
    the per-step Python cost of the scripted leader's path queries (one per path of the
    family in use); at 32 the environment took 83% of PPO's wall-clock time, at 128 …"""
    seed: int = 0
    out: str = "runs/ppo"
    env: dict[str, Any] = field(
        default_factory=lambda: {"action_type": "unicycle", "slip_signals": True}
    )
    """EnvConfig options and Scenario overrides of the training env (e.g. residual: lpsi_io).
    Default: normalised (v, ω) commands through the wheel-speed PI loop, slip signals
    observed — the setting that learned (docs/training.md); torque actions did not."""
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    normalize_observations: bool = True
    normalize_rewards: bool = True
    clip_reward: float = 1e4
    """VecNormalize's bound on the normalised reward. SB3's default (10) would clip the
    termination penalty to the size of a few bad steps, so that breaking the formation
    costs the learner no more than carrying on badly; 1e4 keeps its full weight."""
    eval_scenario: str = "held_out"
    eval_episodes: int = 64
    eval_freq: int = 2_000_000
    """Evaluate on ``eval_scenario`` every this many timesteps (0: never)."""
    eval_seed: int = 10_000
    """Seed of the held-out evaluation draws (disjoint from the training seeds by default)."""
    checkpoint_freq: int = 10_000_000
    """Save a checkpoint every this many timesteps (0: never)."""
    time_limit_minutes: float | None = None
    """Stop training after this many wall-clock minutes (checked every vector step)."""
    progress_bar: bool = True
    tensorboard: bool = True
    residual_start: str = "baseline"
    """With ``env: {residual: NAME}``: "baseline" zeroes the policy's action-mean layer so the
    residual follower starts exactly as its baseline (train/residual_start.py); "random"
    keeps SB3's initialisation (a small non-zero residual)."""

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"TrainConfig.algo = {self.algo!r} is not one of {list(ALGORITHMS)}")
        for name, low in (
            ("timesteps", 1),
            ("num_formations", 1),
            ("eval_episodes", 1),
            ("eval_freq", 0),
            ("checkpoint_freq", 0),
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < low:
                raise ValueError(f"TrainConfig.{name} = {value!r} must be an integer >= {low}")
        if self.residual_start not in RESIDUAL_STARTS:
            raise ValueError(
                f"TrainConfig.residual_start = {self.residual_start!r} is not one of "
                f"{list(RESIDUAL_STARTS)}"
            )
        limit = self.time_limit_minutes
        if limit is not None and not (isinstance(limit, int | float) and limit > 0):
            raise ValueError(f"TrainConfig.time_limit_minutes = {limit!r} must be > 0 or None")

    def algorithm_kwargs(self) -> dict[str, Any]:
        """The SB3 constructor keywords: the defaults of ``algo`` updated by hyperparameters."""
        kwargs = {k: (dict(v) if isinstance(v, dict) else v)
                  for k, v in DEFAULT_HYPERPARAMETERS[self.algo].items()}  # fmt: skip
        for key, value in self.hyperparameters.items():
            if key == "policy_kwargs" and isinstance(value, dict):
                kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), **value}
            else:
                kwargs[key] = value
        return kwargs

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_file(cls, filename: str | Path, **overrides: Any) -> TrainConfig:
        """Fields from a YAML/JSON file, then ``overrides`` (None values are ignored)."""
        import json

        import yaml

        text = Path(filename).read_text()
        data = (
            yaml.safe_load(text) if str(filename).endswith((".yaml", ".yml")) else json.loads(text)
        )
        return cls.from_dict(
            {**(data or {}), **{k: v for k, v in overrides.items() if v is not None}}
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        valid = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - valid)
        if unknown:
            raise ValueError(f"TrainConfig: unknown field(s) {unknown}; valid: {sorted(valid)}")
        return cls(**data)
