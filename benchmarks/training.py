"""Throughput of the whole training loop (training issue, 'Training throughput').

Usage: python benchmarks/training.py [--repeats 3] [--timesteps 200000] [--json]

SB3 PPO, MlpPolicy, the DEFAULT TrainConfig (32 formations x 2 followers of the `random`
scenario, n_steps 256, batch 2048, 5 epochs, VecNormalize), evaluation and checkpoints off:
env-steps/s of the whole loop (collection + updates) and the fraction of that time spent
inside the environment (VecEnv reset/step). Medians of --repeats runs, each in a fresh folder.
With --json the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--timesteps", type=int, default=200_000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    from train.config import TrainConfig
    from train.run import train

    rates, fractions = [], []
    for repeat in range(args.repeats):
        with tempfile.TemporaryDirectory() as folder:
            config = TrainConfig(
                timesteps=args.timesteps,
                out=folder,
                seed=repeat,
                eval_freq=0,
                checkpoint_freq=0,
                progress_bar=False,
                tensorboard=False,
            )
            summary = train(config)
        rates.append(summary["env_steps_per_second"])
        fractions.append(summary["env_time_fraction"])
        print(f"run {repeat}: {rates[-1]:,.0f} env-steps/s, {100 * fractions[-1]:.0f}% in the env")
    result = {
        "env_steps_per_second": statistics.median(rates),
        "env_time_fraction": statistics.median(fractions),
        "timesteps": args.timesteps,
    }
    print(
        f"PPO default config: {result['env_steps_per_second']:,.0f} env-steps/s (median of "
        f"{args.repeats}), {100 * result['env_time_fraction']:.0f}% of the time in the env"
    )
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
