"""How much of a residual's effect on the return survives the episodes' own spread?

Usage: python benchmarks/paired_signal.py [--directions 32] [--episodes 16] [--sigma 0.02]

Starts a residual MLP over `lpsi_kinematic` exactly at its baseline (train/es.py), draws
``directions`` random parameter perturbations ε and scores θ ± σε on the training family
(12 s episodes) twice: on the SAME ``episodes`` episodes (paired, as train/es.py does) and on
independent ones (as any estimate from separate rollouts sees them). Prints the spread of the
difference R(θ + σε) − R(θ − σε) across directions in both cases: paired, it is the effect of
ε; unpaired, the effect plus the difference of two independent sets of episodes.
docs/training.md ("Why residual PPO failed") quotes the figures.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from formation_env.episode import resolve
from train.es import MLPPopulation, PairedEpisodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--directions", type=int, default=32)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--sigma", type=float, default=0.02)
    args = parser.parse_args()
    options = {"action_type": "unicycle", "slip_signals": True, "residual": "lpsi_kinematic",
               "residual_scale": 0.5, "episode_length": 12.0}  # fmt: skip
    scenario, config = resolve("random", options)
    rng = np.random.default_rng(0)
    run = PairedEpisodes(scenario, config, 2 * args.directions, args.episodes)
    population = MLPPopulation(run.run.observation_size, (32, 32))
    theta = population.initial(rng)
    start = time.perf_counter()
    probe = PairedEpisodes(scenario, config, 1, 64)
    seen = probe.returns(population, theta[None], (0.0, 1.0), seed=1, record=True)
    normalization = (seen["observations"].mean(0), seen["observations"].std(0) + 1e-4)
    noise = rng.standard_normal((args.directions, population.size))
    thetas = np.concatenate([theta + args.sigma * noise, theta - args.sigma * noise])
    k = args.directions
    for paired in (True, False):
        reward = run.returns(population, thetas, normalization, seed=2, paired=paired)["reward"]
        difference = reward[:k] - reward[k:]
        label = "paired (same episodes)" if paired else "unpaired (own episodes)"
        print(f"{label:24s}: R(θ+σε) − R(θ−σε) over {k} directions: mean "
              f"{difference.mean():+.5f}, std {difference.std(ddof=1):.5f} reward/step "
              f"(returns {reward.mean():.4f})")  # fmt: skip
        if paired:
            effect = difference
        else:
            spread = difference
    ratio = (spread.std(ddof=1) / effect.std(ddof=1)) ** 2
    agree = np.corrcoef(effect, spread)[0, 1]
    print(f"variance ratio unpaired/paired: {ratio:.0f} (an unpaired estimate needs ~{ratio:.0f}x "
          f"the episodes for the same precision); correlation of the two: {agree:+.2f}; "
          f"{time.perf_counter() - start:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
