"""Residual learning over a baseline: does PPO keep (or improve on) the baseline's return?

Usage: python benchmarks/residual_learning.py [--baseline lpsi_kinematic] [--steps 1.2e6]
       [--log-std -2.5] [--zero] [--gae-lambda 0.95] [--n-steps 64] [--lr 3e-4]
       [--warmup 0]

Trains a residual PPO follower on the `random` family (128 formations, the project's PPO
defaults otherwise) and prints, every quarter of the run, the DETERMINISTIC policy's mean
reward per step and its broken formations on 64 fixed episodes of the same family (seed 5),
next to the baseline's (zero residual). ``--zero`` starts the policy exactly at its baseline
(train/residual_start.py), ``--warmup N`` freezes the actor for the first N steps (the critic
learns alone). docs/training.md ("Residual learning: what we measured") quotes the runs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from formation_env import make_vec_env
from train.residual_start import start_at_baseline


def deterministic_return(model, normalizer, baseline: str) -> tuple[float, int]:
    """Mean reward per step and broken count of 64 seeded `random` episodes (model None: the
    baseline alone)."""
    venv = make_vec_env("random", 64, seed=5, residual=baseline)
    observations = venv.reset()
    total, done, broken = np.zeros(venv.num_envs), np.zeros(venv.num_envs, bool), 0
    steps = venv.episodes.scenario.max_steps
    for _ in range(steps):
        if model is None:
            actions = np.zeros((venv.num_envs, 2))
        else:
            actions = model.predict(normalizer.normalize_obs(observations), deterministic=True)[0]
        observations, rewards, dones, infos = venv.step(actions)
        total += np.where(done, 0.0, rewards)
        broken += sum(int(infos[i]["termination"] != 0) for i in np.flatnonzero(dones & ~done))
        done |= dones
        if done.all():
            break
    return float(total.mean() / steps), broken


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="lpsi_kinematic")
    parser.add_argument("--steps", type=float, default=1.2e6)
    parser.add_argument("--log-std", type=float, default=-2.5)
    parser.add_argument("--zero", action="store_true", help="start exactly at the baseline")
    parser.add_argument("--gae-lambda", type=float, default=0.95)
    parser.add_argument("--n-steps", type=int, default=64)
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--warmup", type=float, default=0, help="actor frozen for these steps")
    args = parser.parse_args()
    torch.set_num_threads(1)
    steps = int(args.steps)
    train = VecNormalize(
        VecMonitor(make_vec_env("random", 128, seed=1, residual=args.baseline)), clip_reward=1e4
    )
    model = PPO(
        "MlpPolicy", train, n_steps=args.n_steps, batch_size=4096, n_epochs=5,
        learning_rate=args.lr, gae_lambda=args.gae_lambda, device="cpu", seed=0,
        policy_kwargs=dict(net_arch=[64, 64], log_std_init=args.log_std),
    )  # fmt: skip
    if args.zero:
        start_at_baseline(model)
    policy = model.policy
    actor = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(),
             policy.log_std]  # fmt: skip

    class Report(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next = 0

        def _on_rollout_start(self) -> None:
            for parameter in actor:
                parameter.requires_grad_(self.num_timesteps >= args.warmup)

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                value, broken = deterministic_return(self.model, train, args.baseline)
                print(f"{self.num_timesteps:>9,d} steps: {value:.4f} per step, {broken} broken",
                      flush=True)  # fmt: skip
                self.next += steps // 4
            return True

    value, broken = deterministic_return(None, None, args.baseline)
    print(f"baseline {args.baseline}: {value:.4f} per step, {broken} broken", flush=True)
    start = time.perf_counter()
    model.learn(steps, callback=Report())
    value, broken = deterministic_return(model, train, args.baseline)
    print(f"final: {value:.4f} per step, {broken} broken ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
