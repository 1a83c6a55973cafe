"""``train_rllib(config)``: PPO (IPPO, or MAPPO with ``centralised_critic``) on Ray RLlib, each
env runner stepping many formations in one BatchSim (:mod:`train.rllib.config`).

Writes into ``config.out``: ``config.yaml``, ``checkpoint/`` (RLlib's ``save_to_path``: the
algorithm, its module and optimiser, for ``--resume``), ``progress.jsonl`` (one line of metrics
per iteration), ``tb/`` (TensorBoard, when installed), ``policy.npz`` + ``policy.policy.json``
(the exported follower: ``agents.load`` / ``formation evaluate`` take it, or the folder),
``best_policy.npz`` (the lowest held-out d_P), ``evaluations.json`` and ``summary.json``.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import time
from pathlib import Path
from typing import Any

from train.rllib.config import RLlibConfig, ppo_config

PROGRESS_KEYS = {
    "episode_return_mean": ("env_runners", "episode_return_mean"),
    "episode_len_mean": ("env_runners", "episode_len_mean"),
    "iteration_seconds": ("time_this_iter_s",),
    "vf_explained_var": ("learners", "default_policy", "vf_explained_var"),
    "policy_loss": ("learners", "default_policy", "policy_loss"),
    "vf_loss": ("learners", "default_policy", "vf_loss"),
    "entropy": ("learners", "default_policy", "entropy"),
}
"""What ``progress.jsonl`` and TensorBoard record of RLlib's result dict."""
LIFETIME = ("env_runners", "num_env_steps_sampled_lifetime")


def _get(result: dict[str, Any], keys: tuple[str, ...]) -> float | None:
    """A finite number of RLlib's nested result dict (numpy scalars too), else None."""
    for key in keys:
        if not isinstance(result, dict) or key not in result:
            return None
        result = result[key]
    if isinstance(result, bool) or not isinstance(result, numbers.Real):
        return None
    return float(result) if math.isfinite(result) else None


def start_ray(address: str | None, env_runners: int) -> bool:
    """Join ``address`` or start Ray here (with a CPU for the driver and each runner, as RLlib
    asks for them even on a 2-core machine); False when Ray was already running."""
    import ray

    if ray.is_initialized():
        return False
    if address is not None:
        ray.init(address=address)
    else:
        # Ray nices its workers (15) by default; here the env runners ARE the work, and on a
        # shared machine a niced runner samples at a fraction of the driver's rate.
        os.environ.setdefault("RAY_worker_niceness", "0")
        cpus = max(os.cpu_count() or 1, env_runners + 1)
        # "local": a new Ray here, even where `ray start` left a cluster that a bare
        # ray.init() would join (and refuse num_cpus for)
        ray.init(address="local", num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    return True


def metadata_of(config: RLlibConfig) -> dict[str, Any]:
    """The env options the follower is trained with (the exported model's sidecar)."""
    from formation_env.slot_vector import make_slot_vector_env
    from train.metadata import env_metadata

    episodes = make_slot_vector_env(config.scenario, 1, **config.env).episodes
    return {
        **env_metadata("rllib_ppo", episodes, config),
        "centralised_critic": config.centralised_critic,
    }


class _Log:
    """``progress.jsonl`` and, when tensorboard is installed, ``tb/``."""

    def __init__(self, out: Path) -> None:
        self.file = out / "progress.jsonl"
        self.writer = None
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(str(out / "tb"))
        except ImportError:
            pass

    def last_timesteps(self) -> int:
        if not self.file.is_file():
            return 0
        lines = self.file.read_text().splitlines()
        return int(json.loads(lines[-1])["timesteps"]) if lines else 0

    def write(self, record: dict[str, Any]) -> None:
        with self.file.open("a") as stream:
            stream.write(json.dumps(record) + "\n")
        if self.writer is not None:
            for key, value in record.items():
                if key != "timesteps" and value is not None:
                    self.writer.add_scalar(f"rllib/{key}", value, record["timesteps"])
            self.writer.flush()


def _evaluate(config: RLlibConfig, out: Path, policy_file: Path, timesteps: int) -> dict:
    """Held-out d_P of the exported follower; appended to ``evaluations.json``."""
    import shutil

    import agents
    from formation_env.presets import get as get_scenario
    from train.evaluate import run_episodes, summarize

    policy = agents.load(policy_file)
    metrics = run_episodes(
        policy, get_scenario(config.eval_scenario), config.eval_episodes, config.eval_seed
    )
    table = summarize(metrics)["all"]
    record = {
        "timesteps": timesteps,
        "procrustes_mean": table["procrustes_mean"]["mean"],
        "broken": table["broken"]["mean"],
        "reward": table["reward"]["mean"],
    }
    history_file = out / "evaluations.json"
    history = json.loads(history_file.read_text()) if history_file.is_file() else []
    if record["procrustes_mean"] < min((h["procrustes_mean"] for h in history), default=1e300):
        shutil.copy(policy_file, out / "best_policy.npz")
        shutil.copy(policy_file.with_suffix(".policy.json"), out / "best_policy.policy.json")
    history_file.write_text(json.dumps([*history, record], indent=2))
    return record


def train_rllib(config: RLlibConfig, resume: bool = False) -> dict[str, Any]:
    """Train (or, with ``resume``, continue ``config.out/checkpoint`` until the total of
    ``config.timesteps``); returns the summary written to ``summary.json``."""
    import yaml

    from train.rllib.export import export

    out = Path(config.out)
    checkpoint = out / "checkpoint"
    if resume and not checkpoint.is_dir():
        raise FileNotFoundError(f"--resume: no {checkpoint} to continue from")
    out.mkdir(parents=True, exist_ok=True)
    metadata = metadata_of(config)
    (out / "config.yaml").write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
    log = _Log(out)
    if not resume:
        for stale in ("progress.jsonl", "evaluations.json"):
            (out / stale).unlink(missing_ok=True)
    started = start_ray(config.address, config.env_runners)
    algo = ppo_config(config).build_algo()
    try:
        if resume:
            algo.restore_from_path(str(checkpoint.resolve()))
        start_steps = timesteps = log.last_timesteps() if resume else 0
        # RLlib's lifetime count of sampled steps (the runners' sum, whatever their number),
        # as it stands after a restore: every iteration adds its increase
        sampled = algo.metrics.peek(LIFETIME, default=0)
        iteration, start = 0, time.perf_counter()
        while timesteps < config.timesteps:
            result = algo.train()
            iteration += 1
            lifetime = _get(result, LIFETIME) or sampled
            timesteps += int(lifetime - sampled)
            sampled = lifetime
            record = {"timesteps": timesteps, "iteration": int(result["training_iteration"])}
            record |= {name: _get(result, keys) for name, keys in PROGRESS_KEYS.items()}
            log.write(record)
            if config.checkpoint_every and iteration % config.checkpoint_every == 0:
                algo.save_to_path(str(checkpoint.resolve()))
                policy = export(algo.get_module(), out / "policy.npz", metadata)
                if config.eval_episodes:
                    _evaluate(config, out, policy, timesteps)
        wall = time.perf_counter() - start
        algo.save_to_path(str(checkpoint.resolve()))
        policy = export(algo.get_module(), out / "policy.npz", metadata)
        evaluation = None
        if config.eval_episodes and iteration > 0:
            evaluation = _evaluate(config, out, policy, timesteps)
    finally:
        algo.stop()
        if started:
            import ray

            ray.shutdown()
    trained = timesteps - start_steps
    summary = {
        "timesteps": timesteps,
        "trained_steps": trained,
        "iterations": iteration,
        "wall_seconds": wall,
        "env_steps_per_second": trained / wall if wall > 0 else None,
        "env_runners": config.env_runners,
        "formations_per_runner": config.num_formations,
        "centralised_critic": config.centralised_critic,
        "held_out": evaluation,
        "resumed_from": start_steps if resume else None,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
