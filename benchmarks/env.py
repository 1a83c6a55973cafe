"""Throughput of the RL faces (environment issue, 'Speed').

Usage: python benchmarks/env.py [--repeats 5] [--json]

- parallel_env, slip plant, leader + 2 followers, control 20 ms (20 RK4 substeps): env-steps/s
  (plain env) and the split of the step time (timers around the parts of a second env):
  physics, the compiled outcome with the scripted leader's law, the rest of the episodes'
  step, the PettingZoo face (dicts, infos);
- gymnasium.make("formation_env/Follower-v0"), slip plant, one learner and a scripted
  `lpsi_io` teammate, then an `lpsi_slip` teammate (with the slip-sensitive `leader_slip`),
  then the kinematic plant of paper A (`kanayama` leader; `lpsi_kinematic`, then `smc`, then
  `itvsmc` teammates): steps/s;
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


PARTS = ("physics", "outcome_and_leader", "rest", "face")
"""The split of a step (see _split)."""


def _parallel_env():
    from formation_env import parallel_env

    env = parallel_env("paper_b_mu07", formation_broken_distance=None, **FAST)
    env.reset(seed=0)
    actions = {a: np.array([0.1, 0.1]) for a in env.possible_agents}
    return env, actions


def _run(env, actions, steps: int) -> float:
    env.step(actions)
    start = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step(actions)
    return time.perf_counter() - start


def _parallel(steps: int) -> float:
    """env-steps/s of the plain env."""
    env, actions = _parallel_env()
    return steps / _run(env, actions, steps)


def _split(steps: int) -> dict[str, float]:
    """Microseconds per step in each part (timers wrapped around the parts of one env):
    physics = BatchSim.advance (μ update, the compiled kernel and its dispatch, the recorded
    actions and times); outcome_and_leader = the one compiled call after it
    (baselines/fused_step.py: the measurement, observations, d_P, errors, collisions, reward
    terms, episode-end flags and the scripted leader's law for the next step) with its
    dispatch; rest = the rest of FormationEpisodes.step (the learners' commands in one small
    compiled call, action checks, output buffers, the FormationView, the info); face = the
    PettingZoo face around it (action dict to array, the observation/reward/flag dicts, the
    infos)."""
    env, actions = _parallel_env()
    episodes = env.episodes
    if episodes._laws is None:
        raise RuntimeError("benchmarks/env.py: the env did not take the fused route")
    spent = dict.fromkeys(("physics", "outcome_and_leader", "episodes"), 0.0)

    def timed(part, inner):
        def call(*args, **kwargs):
            start = time.perf_counter()
            out = inner(*args, **kwargs)
            spent[part] += time.perf_counter() - start
            return out

        return call

    episodes.sim.advance = timed("physics", episodes.sim.advance)
    episodes._scripted_call = timed("outcome_and_leader", episodes._scripted_call)
    episodes.step = timed("episodes", episodes.step)
    _run(env, actions, 10)
    spent.update(dict.fromkeys(spent, 0.0))
    elapsed = _run(env, actions, steps)
    micro = {part: spent[part] * 1e6 / steps for part in spent}
    inside = micro.pop("episodes")  # FormationEpisodes.step: everything but the face
    micro["face"] = elapsed * 1e6 / steps - inside
    micro["rest"] = inside - micro["physics"] - micro["outcome_and_leader"]
    return micro


def time_vec(venv, steps: int) -> float:
    """Seconds per ``venv.step`` with constant actions (after one untimed step)."""
    venv.reset()
    actions = np.full((venv.num_envs, 2), 0.1)
    venv.step(actions)
    start = time.perf_counter()
    for _ in range(steps):
        venv.step(actions)
    return (time.perf_counter() - start) / steps


def _single(steps: int, teammates: str = "lpsi_io") -> float:
    import gymnasium

    import formation_env  # noqa: F401 (registers Follower-v0)

    leader = {"leader_policy": "leader_slip"} if teammates == "lpsi_slip" else {}
    kinematic = teammates in ("lpsi_kinematic", "smc", "itvsmc")
    scenario = "paper_a_case1" if kinematic else "paper_b_mu07"
    env = gymnasium.make("formation_env/Follower-v0", scenario=scenario,
                         teammates=teammates, formation_broken_distance=None, **leader,
                         **FAST)  # fmt: skip
    env.reset(seed=0)
    action = np.array([0.1, 0.1])
    for _ in range(50):
        env.step(action)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def _vec(steps: int, formations: int = 4096) -> float:
    from formation_env import make_vec_env

    venv = make_vec_env("paper_b_mu07", num_formations=formations, seed=0, **FAST)
    return venv.num_envs / time_vec(venv, steps)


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
    rate = statistics.median(_parallel(2000) for _ in range(args.repeats))
    splits = [_split(2000) for _ in range(args.repeats)]
    micro = {part: statistics.median(s[part] for s in splits) for part in PARTS}
    total = sum(micro.values())
    print(f"parallel_env slip L+2F, 20 ms control: {rate:,.0f} env-steps/s")
    print(
        "  split of a step (us, share; timers around the parts): "
        + ", ".join(f"{p} {micro[p]:.1f} ({micro[p] / total:.0%})" for p in PARTS)
    )
    single = statistics.median(_single(2000) for _ in range(args.repeats))
    print(f"Follower-v0 slip, 1 learner + scripted lpsi_io teammate: {single:,.0f} steps/s")
    slip = statistics.median(_single(2000, "lpsi_slip") for _ in range(args.repeats))
    print(f"Follower-v0 slip, 1 learner + scripted lpsi_slip teammate: {slip:,.0f} steps/s")
    kinematic = statistics.median(_single(2000, "lpsi_kinematic") for _ in range(args.repeats))
    print(
        f"Follower-v0 kinematic (paper A case 1, kanayama leader), 1 learner + 2 scripted "
        f"lpsi_kinematic teammates: {kinematic:,.0f} steps/s"
    )
    sliding = {law: statistics.median(_single(2000, law) for _ in range(args.repeats))
               for law in ("smc", "itvsmc")}  # fmt: skip
    for law, value in sliding.items():
        print(f"Follower-v0 kinematic (paper A case 1), 1 learner + 2 scripted {law} teammates: "
              f"{value:,.0f} steps/s")  # fmt: skip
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
            "parallel_env_split_us": {p: round(micro[p], 2) for p in PARTS},
            "follower_v0_steps_per_s": round(single, 1),
            "follower_v0_lpsi_slip_steps_per_s": round(slip, 1),
            "follower_v0_kinematic_steps_per_s": round(kinematic, 1),
            "follower_v0_smc_steps_per_s": round(sliding["smc"], 1),
            "follower_v0_itvsmc_steps_per_s": round(sliding["itvsmc"], 1),
            "vec_env_4096_follower_steps_per_s": round(vec, 1),
            "rgb_array_frame_ms": round(frame, 3),
        }))  # fmt: skip


if __name__ == "__main__":
    main()
