"""Every follower baseline under the named sensor-noise levels, and the slip-sensitive law's
broadcast filter (docs/beyond.md, "Sensor noise and delay").

Usage: python benchmarks/sensor_noise.py [--episodes 64] [--seed 20000] [--scenario held_out]

Prints a markdown table: mean time-averaged d_P ± 95 % CI and the broken share per policy and
noise level ("none", "low", "high": formation_env.sensor_noise.NOISE_LEVELS), then lpsi_slip
with the broadcast low-pass time constant T_f swept. Every row runs the same episodes.
"""

from __future__ import annotations

import argparse
import time

import baselines
from formation_env.presets import get
from train.evaluate import mean_ci, proportion_ci, run_episodes

FOLLOWERS = ("lpsi_kinematic", "lpsi_io", "lpsi_slip", "lpsi_slip_estimated",
             "lpsi_slip_robust", "itvsmc", "smc")  # fmt: skip
LEVELS = ("none", "low", "high")
FILTERS = (0.0, 0.1, 0.3, 1.0)


def cell(metrics) -> str:
    d = mean_ci(metrics["procrustes_mean"])
    b = proportion_ci(metrics["broken"])
    return f"{d['mean']:.3f} ± {d['ci']:.3f}, {100 * b['mean']:.0f} %"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=20000)
    parser.add_argument("--scenario", default="held_out")
    args = parser.parse_args()
    start = time.perf_counter()
    base = get(args.scenario)
    scenarios = {level: base.replace(sensor_noise=level) for level in LEVELS}
    print(f"{args.scenario}, {args.episodes} episodes from seed {args.seed}: "
          "mean d_P (m) ± 95 % CI, broken share\n")  # fmt: skip
    print("| policy | " + " | ".join(f"noise {level}" for level in LEVELS) + " |")
    print("|---|" + "---|" * len(LEVELS))
    for name in FOLLOWERS:
        cells = [cell(run_episodes(baselines.make(name), scenarios[level], args.episodes,
                                   args.seed)) for level in LEVELS]  # fmt: skip
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    print("\nlpsi_slip, the leader's broadcast low-passed with time constant T_f before use\n")
    print("| T_f (s) | " + " | ".join(f"noise {level}" for level in LEVELS) + " |")
    print("|---|" + "---|" * len(LEVELS))
    for time_constant in FILTERS:
        law = {"jerk_filter": time_constant}
        cells = [cell(run_episodes(baselines.make("lpsi_slip", **law), scenarios[level],
                                   args.episodes, args.seed)) for level in LEVELS]  # fmt: skip
        print(f"| {time_constant:g} | " + " | ".join(cells) + " |", flush=True)
    print(f"\n({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
