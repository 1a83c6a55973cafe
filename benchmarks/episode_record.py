"""Record seeded episodes on every plant and env option, or compare two recordings bit by bit.

Usage:
    python benchmarks/episode_record.py record OUT.npz [--steps 120]
    python benchmarks/episode_record.py compare A.npz B.npz

A refactoring of the observation, reward or episode-end code must leave every number the
environment returns unchanged: record on the old commit, record on the new one, compare.
Only the public faces are used (PettingZoo parallel env, SB3 VecEnv with partial resets, the
Gymnasium follower env, baselines' rollout and train's evaluation), so the script runs on
either side of a change of internals.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

CASES = {  # name: (scenario, overrides)
    "kinematic": ("paper_a_case1", {"episode_length": 2.0}),
    "rigid": ("paper_b_no_slip", {}),
    "slip": ("paper_b_mu03", {}),
    "slip_signals_mu": ("random", {"slip_signals": True, "true_mu": True}),
    "unicycle_team": ("random", {"action_type": "unicycle", "team_reward": True}),
    "residual": ("random", {"residual": "lpsi_io", "residual_scale": 0.3}),
    "noise_delay": (
        "random",
        {"observation_noise": 0.05, "observation_delay": 2, "action_delay": 1},
    ),  # fmt: skip
    "broken": ("random", {"formation_broken_distance": 0.5, "collision_radius": 0.2}),
}


REASONS = (None, "diverged", "collision", "formation_broken")


def _actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return rng.uniform(-1.2, 1.2, shape)


def _terms(info: dict) -> list[float]:
    """An agent's reward terms, in order (a nested dict before 0.2, flat reward_* keys since)."""
    if "reward_terms" in info:
        return list(info["reward_terms"].values())
    return [v for k, v in info.items() if k.startswith("reward_")]


def record_parallel(name: str, scenario: str, overrides: dict, steps: int) -> dict:
    from formation_env import parallel_env

    env = parallel_env(scenario, **overrides)
    rng = np.random.default_rng(1)
    out: dict[str, list] = {"obs": [], "reward": [], "done": [], "procrustes": [], "terms": []}
    obs, _ = env.reset(seed=3)
    out["obs"].append(np.stack([obs[a] for a in env.possible_agents]))
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset()
            out["obs"].append(np.stack([obs[a] for a in env.possible_agents]))
            continue
        act = _actions(rng, (len(env.agents), 2))
        obs, rew, term, trunc, info = env.step(dict(zip(env.agents, act, strict=True)))
        agents = list(obs)
        out["obs"].append(np.stack([obs[a] for a in agents]))
        out["reward"].append(np.array([rew[a] for a in agents]))
        out["done"].append(np.array([term[a] for a in agents] + [trunc[a] for a in agents]))
        out["procrustes"].append(np.array([info[a]["procrustes"] for a in agents]))
        out["terms"].append(np.array([_terms(info[a]) for a in agents]))
        reason = info[agents[0]]["termination"]
        code = reason if isinstance(reason, int) else REASONS.index(reason)  # a name before 0.2
        out.setdefault("termination", []).append(np.array([code]))
    return {f"{name}/parallel/{k}": np.concatenate([np.ravel(v) for v in vals])
            for k, vals in out.items() if vals}  # fmt: skip


def record_vec(name: str, scenario: str, overrides: dict, steps: int) -> dict:
    from formation_env import make_vec_env

    venv = make_vec_env(scenario, num_formations=4, seed=5, **overrides)
    rng = np.random.default_rng(2)
    out: dict[str, list] = {"obs": [venv.reset()], "reward": [], "done": [], "terminal": []}
    for _ in range(steps):
        obs, rew, done, infos = venv.step(_actions(rng, (venv.num_envs, 2)))
        out["obs"].append(obs)
        out["reward"].append(rew)
        out["done"].append(done)
        for slot in infos:
            if "terminal_observation" in slot:
                out["terminal"].append(slot["terminal_observation"])
                out["terminal"].append(np.array([slot["TimeLimit.truncated"]], float))
        out.setdefault("info_terms", []).append(np.asarray(venv.last_info["reward_terms"].array))
    return {f"{name}/vec/{k}": np.concatenate([np.ravel(v) for v in vals])
            for k, vals in out.items() if vals}  # fmt: skip


def record_single(steps: int) -> dict:
    import gymnasium as gym

    import formation_env  # noqa: F401 (registers Follower-v0)

    env = gym.make("formation_env/Follower-v0", scenario="random", follower=1, slip_signals=True)
    rng = np.random.default_rng(4)
    obs, _ = env.reset(seed=7)
    rows = [obs]
    for _ in range(steps):
        obs, rew, term, trunc, info = env.step(_actions(rng, (2,)))
        rows += [obs, np.array([rew, term, trunc, info["procrustes"]])]
        if term or trunc:
            obs, _ = env.reset()
            rows.append(obs)
    return {"single/all": np.concatenate([np.ravel(r).astype(float) for r in rows])}


def record_baselines() -> dict:
    import baselines
    from baselines.rollout import rollout
    from formation_env.presets import get
    from train.evaluate import run_episodes

    scenario = get("random").replace(episode_length=3.0)
    out = {}
    for follower in ("lpsi_io", "lpsi_kinematic"):
        trajectory = rollout(
            scenario, baselines.make(scenario.leader_policy, scenario=scenario),
            baselines.make(follower), batch_size=3, seed=11,
        )  # fmt: skip
        out[f"rollout/{follower}/procrustes"] = trajectory.procrustes.ravel()
        out[f"rollout/{follower}/look_ahead"] = trajectory.look_ahead.ravel()
        metrics = run_episodes(baselines.make(follower), scenario, episodes=3, seed=13)
        for key, value in metrics.items():
            out[f"evaluate/{follower}/{key}"] = np.ravel(value).astype(float)
    return out


def record(path: str, steps: int) -> None:
    data: dict[str, np.ndarray] = {}
    for name, (scenario, overrides) in CASES.items():
        data |= record_parallel(name, scenario, overrides, steps)
        data |= record_vec(name, scenario, overrides, steps)
    data |= record_single(steps)
    data |= record_baselines()
    np.savez(path, **data)
    print(f"{len(data)} arrays, {sum(v.size for v in data.values())} numbers -> {path}")


def compare(a: str, b: str) -> int:
    with np.load(a) as left, np.load(b) as right:
        keys = sorted(set(left) | set(right))
        bad = 0
        for key in keys:
            if key not in left or key not in right:
                print(f"MISSING {key}")
                bad += 1
                continue
            x, y = left[key], right[key]
            same = x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
            if not same:
                bad += 1
                diff = np.nanmax(np.abs(x - y)) if x.shape == y.shape else "shape"
                print(f"DIFFERS {key}: {x.shape} vs {y.shape}, max |diff| {diff}")
        print(f"{len(keys) - bad}/{len(keys)} arrays bit-identical")
        return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out")
    rec.add_argument("--steps", type=int, default=120)
    cmp_ = sub.add_parser("compare")
    cmp_.add_argument("a")
    cmp_.add_argument("b")
    args = parser.parse_args()
    if args.command == "record":
        record(args.out, args.steps)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
