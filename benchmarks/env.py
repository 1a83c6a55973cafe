"""Throughput of the RL faces (environment issue, 'Speed').

Usage: python benchmarks/env.py [--repeats 5] [--json]

- parallel_env, slip plant, leader + 2 followers, control 20 ms (20 RK4 substeps): env-steps/s
  and the split between the physics (BatchSim.step) and everything else (scripted leader,
  observations, rewards, infos, dict assembly);
- PettingZoo's own performance_benchmark on the AEC env;
- make_vec_env, slip plant, 4096 formations x 2 followers: follower-steps/s;
- one rgb_array frame at 600x600.
Medians of --repeats runs. With --json the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


def _parallel(steps: int) -> tuple[float, float]:
    """(env-steps/s, fraction of the time in BatchSim.step)."""
    from formation_env import parallel_env

    env = parallel_env("paper_b_mu07", formation_broken_distance=None, **FAST)
    env.reset(seed=0)
    sim = env.episodes.sim
    physics = [0.0]
    inner = sim.step

    def timed(actions):
        start = time.perf_counter()
        inner(actions)
        physics[0] += time.perf_counter() - start

    sim.step = timed
    actions = {a: np.array([0.1, 0.1]) for a in env.possible_agents}
    env.step(actions)
    physics[0] = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step(actions)
    elapsed = time.perf_counter() - start
    return steps / elapsed, physics[0] / elapsed


def _vec(steps: int, formations: int = 4096) -> float:
    from formation_env import make_vec_env

    venv = make_vec_env("paper_b_mu07", num_formations=formations, seed=0, **FAST)
    venv.reset()
    actions = np.full((venv.num_envs, 2), 0.1)
    venv.step(actions)
    start = time.perf_counter()
    for _ in range(steps):
        venv.step(actions)
    return steps * venv.num_envs / (time.perf_counter() - start)


def _frame(frames: int = 50) -> float:
    from formation_env import BatchSim, get_scenario
    from formation_env.render import Renderer

    scenario = get_scenario("paper_b_mu07")
    sim = BatchSim(scenario)
    renderer = Renderer(scenario)
    renderer.frame(sim)
    times = []
    for _ in range(frames):
        sim.step(np.zeros((1, 3, 2)))
        start = time.perf_counter()
        renderer.frame(sim)
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    runs = [_parallel(2000) for _ in range(args.repeats)]
    rate = statistics.median(r[0] for r in runs)
    share = statistics.median(r[1] for r in runs)
    print(
        f"parallel_env slip L+2F, 20 ms control: {rate:,.0f} env-steps/s (physics {share:.0%}"
        f" of the time, observation/reward/leader/infos {1 - share:.0%})"
    )
    from pettingzoo.test import performance_benchmark

    from formation_env import env

    print("PettingZoo performance_benchmark (AEC):")
    performance_benchmark(env("paper_b_mu07", **FAST))
    vec = statistics.median(_vec(5) for _ in range(args.repeats))
    print(f"make_vec_env slip 4096 formations x 2 followers: {vec:,.0f} follower-steps/s")
    frame = _frame()
    print(f"rgb_array frame 600x600: {frame:.2f} ms (median of 50)")
    if args.json:
        print(json.dumps({
            "parallel_env_steps_per_s": round(rate, 1),
            "parallel_env_physics_fraction": round(share, 3),
            "vec_env_4096_follower_steps_per_s": round(vec, 1),
            "rgb_array_frame_ms": round(frame, 3),
        }))  # fmt: skip


if __name__ == "__main__":
    main()
