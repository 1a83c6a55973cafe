"""What a user's observation entry and reward term cost a step (formation_env.hooks).

Usage: python benchmarks/hooks.py [--repeats 5]

The same entry (own forward speed and turn rate) and term (−0.1 |φ̇|) three ways: absent (the
compiled default), as numpy functions of the FormationView, and as numba functions fused into
the env's compiled step. Slip plant, leader + 2 followers, control 20 ms; the PettingZoo
parallel env (batch 1) and the SB3 VecEnv at 1024 formations. Medians of --repeats runs, in
microseconds per env step.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
from env import _run, time_vec  # benchmarks/env.py: the same timed loops

from formation_env import hook_examples, make_vec_env, parallel_env

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}, "formation_broken_distance": None}


VARIANTS = {
    "compiled default (no hook)": {},
    "numpy hooks": hook_examples.NUMPY,
    "fused numba hooks": hook_examples.COMPILED,
}


def _parallel(options: dict, steps: int) -> float:
    env = parallel_env("paper_b_mu07", **FAST, **options)
    env.reset(seed=0)
    actions = {a: np.array([0.1, 0.1]) for a in env.possible_agents}
    return _run(env, actions, steps) / steps * 1e6


def _vec(options: dict, steps: int, formations: int = 1024) -> float:
    venv = make_vec_env("paper_b_mu07", num_formations=formations, **FAST, **options)
    return time_vec(venv, steps) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    for name, options in VARIANTS.items():
        _parallel(options, 10)  # compile outside the timing
        single = statistics.median(_parallel(options, 2000) for _ in range(args.repeats))
        batch = statistics.median(_vec(options, 20) for _ in range(args.repeats))
        print(f"{name:28s} parallel_env {single:7.1f} us/step   VecEnv x1024 {batch:9.0f} us/step")


if __name__ == "__main__":
    main()
