"""Sampling throughput of the RLlib backend beside SB3's (issue 12, 'Measured scaling').

Usage: python benchmarks/rllib.py [--runners 0,1,2] [--formations 1,64,256] [--repeats 5]
       [--fragment 64] [--json]

RLlib: PPO's env runners as ``formation train --backend rllib`` builds them (the `random`
scenario, 2 followers per formation, every runner one BatchSim of B formations exposed as a
VectorEnv of 2·B follower slots), exploring with the untrained module. One timed call is one
``sample()`` of ``--fragment`` steps per slot on every runner at once (the driver itself with
0 runners, the remote runners in parallel otherwise). SB3: PPO's ``collect_rollouts`` on the
VecEnv of the same B formations, ``--fragment`` steps per slot (n_steps). Both count env-steps
per follower slot, as ``formation train`` counts timesteps. Medians of ``--repeats`` calls
after one warm-up call. With --json the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any


def _ints(text: str) -> list[int]:
    return [int(part) for part in text.split(",") if part.strip()]


def rllib_rates(runners: int, formations: int, fragment: int, repeats: int) -> list[float]:
    """Sampled slot-steps/s of ``repeats`` timed ``sample()`` rounds."""
    from train.rllib.config import RLlibConfig, ppo_config

    config = RLlibConfig(
        num_formations=formations, env_runners=runners, rollout_fragment_length=fragment
    )
    algo = ppo_config(config).build_algo()
    try:
        group = algo.env_runner_group

        def sample_once() -> int:
            if runners == 0:
                episodes = algo.env_runner.sample(explore=True)
                return sum(len(e) for e in episodes)
            per_runner = group.foreach_env_runner(
                lambda runner: sum(len(e) for e in runner.sample(explore=True)),
                local_env_runner=False,
            )
            return sum(per_runner)

        sample_once()  # warm-up: first resets, lazy compilation
        rates = []
        for _ in range(repeats):
            start = time.perf_counter()
            steps = sample_once()
            rates.append(steps / (time.perf_counter() - start))
        return rates
    finally:
        algo.stop()


def sb3_rates(formations: int, fragment: int, repeats: int) -> list[float]:
    """Slot-steps/s of SB3 PPO's rollout collection on the VecEnv (policy + env steps)."""
    from stable_baselines3 import PPO

    from formation_env.vector import make_vec_env

    venv = make_vec_env("random", formations, seed=0, action_type="unicycle", slip_signals=True)
    model = PPO("MlpPolicy", venv, n_steps=fragment, batch_size=64, device="cpu", seed=0)
    _, callback = model._setup_learn(total_timesteps=10**9, callback=None)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, fragment)  # warm-up
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, fragment)
        rates.append(fragment * venv.num_envs / (time.perf_counter() - start))
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runners", default="0,1,2", help="env-runner counts")
    parser.add_argument("--formations", default="1,64,256", help="formations per runner")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--fragment", type=int, default=64, help="steps per slot per call")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    import ray

    from train.rllib.run import start_ray

    results: dict[str, Any] = {"rllib": [], "sb3": [], "cpus": os.cpu_count()}
    runner_counts, formation_counts = _ints(args.runners), _ints(args.formations)
    start_ray(None, max(runner_counts))
    try:
        for runners in runner_counts:
            for formations in formation_counts:
                rates = rllib_rates(runners, formations, args.fragment, args.repeats)
                median = statistics.median(rates)
                results["rllib"].append(
                    {"env_runners": runners, "formations": formations, "env_steps_per_s": median}
                )
                print(
                    f"rllib  {runners} env runner(s) × {formations:4d} formations: "
                    f"{median:10,.0f} env-steps/s (median of {args.repeats})",
                    flush=True,
                )
    finally:
        ray.shutdown()
    for formations in formation_counts:
        median = statistics.median(sb3_rates(formations, args.fragment, args.repeats))
        results["sb3"].append({"formations": formations, "env_steps_per_s": median})
        print(
            f"sb3    collect_rollouts   × {formations:4d} formations: "
            f"{median:10,.0f} env-steps/s (median of {args.repeats})",
            flush=True,
        )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    results["load_average_1min"] = load
    print(f"(env-steps counted per follower slot; {os.cpu_count()} CPUs, load average {load})")
    if args.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
