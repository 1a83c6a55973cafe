"""``train(config)``: SB3 training over the batched VecEnv (parameter sharing over followers).

Writes into ``config.out``: ``config.yaml`` (the resolved configuration), ``final_model.zip``
and ``best_model.zip`` (+ their ``.policy.json`` / ``.normalization.npz`` sidecars, see
:mod:`agents`), ``vecnormalize.pkl`` (the full VecNormalize state, for ``--resume``),
``checkpoints/``, ``evaluations.json`` (held-out evaluations) and its ``learning_curve.png``,
``tb/`` (TensorBoard) and
``summary.json`` (timesteps, wall-clock time, env-steps/s, fraction of the time in the env).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor, VecNormalize

import agents
from formation_env.vector import make_vec_env
from train.callbacks import Checkpoints, HeldOutEvaluation, WallClockLimit, save_model
from train.config import TrainConfig
from train.metadata import env_metadata
from train.progress import ProgressBar, planned_timesteps
from train.residual_start import start_at_baseline


class TimedVecEnv(VecEnvWrapper):
    """Counts the wall-clock seconds spent inside the environment's reset and step."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self.seconds = 0.0

    def reset(self) -> np.ndarray:
        start = time.perf_counter()
        observations = self.venv.reset()
        self.seconds += time.perf_counter() - start
        return observations

    def step_wait(self):
        start = time.perf_counter()
        result = self.venv.step_wait()
        self.seconds += time.perf_counter() - start
        return result


def _metadata(config: TrainConfig, venv: Any) -> dict[str, Any]:
    return env_metadata(config.algo, venv.episodes, config)


def _say(text: str) -> None:
    print(f"formation train: {text}", flush=True)


def _tensorboard(out: Path) -> str | None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return None
    return str(out / "tb")


def train(config: TrainConfig, resume: bool = False) -> dict[str, Any]:
    """Train (or, with ``resume``, continue ``config.out``'s final model until the total of
    ``config.timesteps``); returns the summary written to ``summary.json``."""
    import yaml

    hooked = sorted({"extra_observations", "extra_rewards"} & set(config.env))
    if hooked:
        raise ValueError(
            f"TrainConfig.env: {hooked} hold Python functions, which a saved config and model "
            "cannot record; train a hooked env through the Python API (make_vec_env(..., "
            "extra_observations=...) and SB3 directly: docs/extending.md)"
        )
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    say = _say if config.progress_bar else (lambda text: None)
    from formation_env import cache_guard

    compiling = "" if cache_guard.is_warm() else "; compiling the simulator first (first run only)"
    say(f"building {config.num_formations} formations of {config.scenario}{compiling}")
    base = make_vec_env(config.scenario, config.num_formations, seed=config.seed, **config.env)
    metadata = _metadata(config, base)
    timed = TimedVecEnv(VecMonitor(base))
    algorithm = agents.algorithm_class(config.algo)
    kwargs = config.algorithm_kwargs()
    final = out / "final_model.zip"
    if resume:
        if not final.exists():
            raise FileNotFoundError(f"--resume: no {final} to continue from")
        stats = out / "vecnormalize.pkl"
        venv = VecNormalize.load(str(stats), timed) if stats.exists() else timed
        model = algorithm.load(final, env=venv, device="cpu")
        model.tensorboard_log = _tensorboard(out) if config.tensorboard else None
    else:
        if config.algo == "td3":  # TD3 explores only through action noise
            from stable_baselines3.common.noise import NormalActionNoise

            sigma = float(kwargs.pop("action_noise_std", 0.1))
            kwargs["action_noise"] = NormalActionNoise(np.zeros(2), np.full(2, sigma))
        venv = timed
        if config.normalize_observations or config.normalize_rewards:
            venv = VecNormalize(
                timed,
                norm_obs=config.normalize_observations,
                norm_reward=config.normalize_rewards,
                clip_reward=config.clip_reward,
                gamma=kwargs.get("gamma", 0.99),
            )
        model = algorithm(
            "MlpPolicy",
            venv,
            seed=config.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=_tensorboard(out) if config.tensorboard else None,
            **kwargs,
        )
        if config.env.get("residual") and config.residual_start == "baseline":
            start_at_baseline(model)
    (out / "config.yaml").write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
    callbacks = []
    evaluation = None
    if config.eval_freq > 0:
        evaluation = HeldOutEvaluation(
            out,
            metadata,
            config.eval_scenario,
            config.eval_episodes,
            config.eval_seed,
            config.eval_freq,
        )
        callbacks.append(evaluation)
    if config.checkpoint_freq > 0:
        callbacks.append(Checkpoints(out, metadata, config.checkpoint_freq))
    if config.time_limit_minutes is not None:
        callbacks.append(WallClockLimit(config.time_limit_minutes))
    start_steps = int(model.num_timesteps)
    remaining = config.timesteps - start_steps
    if config.progress_bar and remaining > 0:
        callbacks.append(ProgressBar(planned_timesteps(model, remaining), f"train {config.algo}"))
    start = time.perf_counter()
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            reset_num_timesteps=not resume,
            tb_log_name="run",
        )
    wall = time.perf_counter() - start
    if evaluation is not None and remaining > 0:
        say(f"final evaluation: {config.eval_episodes} episodes of {config.eval_scenario}")
        evaluation.evaluate()  # the final policy is a candidate for best_model too
    save_model(model, final, metadata)
    if (out / "evaluations.json").is_file():
        from train import report

        report.learning_curve({out.name: out}, out / "learning_curve.png")
    if isinstance(model.get_env(), VecNormalize):
        model.get_env().save(str(out / "vecnormalize.pkl"))
    steps = int(model.num_timesteps) - start_steps
    summary = {
        "timesteps": int(model.num_timesteps),
        "trained_steps": steps,
        "wall_seconds": wall,
        "env_steps_per_second": steps / wall if wall > 0 else None,
        "env_time_fraction": timed.seconds / wall if wall > 0 else None,
        "resumed_from": start_steps if resume else None,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
