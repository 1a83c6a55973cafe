"""``max_cycles`` is the episode length in env steps on every face, whatever else is
overridden (a ``sim`` override changes the control step it counts)."""

import gymnasium
import numpy as np
import pytest

import formation_env  # noqa: F401 (registers Follower-v0)
from formation_env import env as aec_env
from formation_env import make_vec_env, parallel_env

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


def _parallel_steps(**overrides):
    e = parallel_env("paper_b_mu07", formation_broken_distance=None, **overrides)
    e.reset(seed=0)
    steps = 0
    while e.agents:
        _, _, terminations, truncations, _ = e.step({a: np.zeros(2) for a in e.agents})
        steps += 1
        assert not any(terminations.values())
    assert all(truncations.values())
    return steps


@pytest.mark.parametrize("sim", [{}, FAST])
def test_parallel_env_truncates_after_max_cycles(sim):
    assert _parallel_steps(max_cycles=37, **sim) == 37


def test_aec_env_truncates_after_max_cycles():
    e = aec_env("paper_b_mu07", max_cycles=23, formation_broken_distance=None, **FAST)
    e.reset(seed=0)
    turns = 0
    for _ in e.agent_iter():
        _, _, termination, truncation, _ = e.last()
        e.step(None if termination or truncation else np.zeros(2, np.float32))
        turns += 1
    assert turns == 23 * 2 + 2  # two agents a step, then each one's final turn


def test_follower_env_and_vec_env_truncate_after_max_cycles():
    single = gymnasium.make(
        "formation_env/Follower-v0", scenario="paper_b_mu07", max_cycles=19,
        formation_broken_distance=None, **FAST,
    )  # fmt: skip
    single.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = single.step(np.zeros(2, np.float32))
        steps += 1
    assert (steps, truncated) == (19, True)
    venv = make_vec_env("paper_b_mu07", num_formations=2, max_cycles=11,
                        formation_broken_distance=None, **FAST)  # fmt: skip
    venv.reset()
    steps, dones = 0, np.zeros(venv.num_envs, bool)
    while not dones.any():
        _, _, dones, infos = venv.step(np.zeros((venv.num_envs, 2)))
        steps += 1
    assert steps == 11 and dones.all() and all(i["TimeLimit.truncated"] for i in infos)


def test_max_cycles_is_checked():
    with pytest.raises(ValueError, match="max_cycles"):
        parallel_env("paper_b_mu07", max_cycles=0)
    with pytest.raises(ValueError, match="disagree"):
        parallel_env("paper_b_mu07", max_cycles=10, episode_length=5.0)
    assert _parallel_steps(max_cycles=10, episode_length=0.2, **FAST) == 10  # consistent


def test_max_cycles_and_episode_length_compare_in_steps():
    e = parallel_env("paper_b_mu07", max_cycles=9, episode_length=0.009)  # 9 × 1 ms: agree
    assert e.scenario.max_steps == 9
