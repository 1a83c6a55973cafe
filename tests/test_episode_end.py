"""Episodes end cleanly on every face: a bad AEC action is refused on its own turn with nothing
changed; a step after the end simulates nothing, warns once and returns the documented value;
a step before reset raises ResetNeeded."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import formation_env  # noqa: F401 (registers Follower-v0)
from formation_env import env as aec_env
from formation_env import parallel_env
from formation_env.single import FollowerEnv


def test_aec_refuses_a_nan_on_its_own_turn_and_is_not_stuck():
    env = aec_env("paper_b_mu07")
    env.reset(seed=0)
    assert env.agent_selection == "follower_0"
    with pytest.raises(ValueError, match="non-finite action for follower_0"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(TypeError, match="follower_0"):
        env.step(["0.1", "0.2"])
    assert env.agent_selection == "follower_0"  # nothing changed
    env.step(np.zeros(2))
    env.step(np.zeros(2))  # follower_1's turn runs the control step
    assert env.unwrapped.episodes.sim.steps[0] == 1
    env.step(np.full(2, 0.1))
    env.step(np.full(2, 0.1))
    assert env.unwrapped.episodes.sim.steps[0] == 2


def test_parallel_step_after_the_end_warns_once_and_simulates_nothing():
    env = parallel_env("paper_b_mu07", max_cycles=2)
    with pytest.raises(ResetNeeded):
        env.step({})
    env.reset(seed=0)
    zeros = {a: np.zeros(2) for a in env.agents}
    env.step(zeros)
    *_, truncations, _ = env.step(zeros)
    assert all(truncations.values()) and env.agents == []
    steps = env.episodes.sim.steps[0]
    with pytest.warns(UserWarning, match="after the episode ended"):
        assert env.step({"nobody": np.zeros(2)}) == ({}, {}, {}, {}, {})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per episode
        assert env.step(zeros) == ({}, {}, {}, {}, {})
    assert env.episodes.sim.steps[0] == steps
    env.reset(seed=1)
    env.step(zeros)
    env.step(zeros)
    with pytest.warns(UserWarning):  # a new episode warns again
        env.step(zeros)


@pytest.mark.parametrize("make", ["registered", "direct"])
def test_gymnasium_step_after_termination_returns_the_end_again_with_zero_reward(make):
    options = {"scenario": "paper_b_mu07", "formation_broken_distance": 1e-3}
    if make == "registered":
        env = gymnasium.make("formation_env/Follower-v0", **options)
    else:
        env = FollowerEnv(**options)
        with pytest.raises(ResetNeeded):
            env.step(np.zeros(2))
    env.reset(seed=0)
    observation, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated and reward < 0
    steps = env.unwrapped.episodes.sim.steps[0]
    with pytest.warns(UserWarning, match="after the episode ended"):
        again = env.step(np.ones(2))
    assert np.array_equal(again[0], observation) and again[1:4] == (0.0, True, False)
    assert again[4] == info
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(np.ones(2))
    assert env.unwrapped.episodes.sim.steps[0] == steps
    env.reset(seed=1)
    assert env.unwrapped.episodes.sim.steps[0] == 0


def test_aec_step_after_the_end_is_pettingzoos_warning_and_changes_nothing():
    env = aec_env("paper_b_mu07", max_cycles=1)
    env.reset(seed=0)
    for _ in range(2):
        env.step(np.zeros(2))  # the control step: both agents truncated
    while env.agents:  # PettingZoo's dead steps take None
        env.step(None)
    steps = env.unwrapped.episodes.sim.steps[0]
    env.step(np.zeros(2))  # after the end: PettingZoo's order enforcing warns, nothing runs
    assert env.unwrapped.episodes.sim.steps[0] == steps == 1


def test_gymnasiums_episode_statistics_wrapper_survives_a_step_after_the_end():
    env = gymnasium.wrappers.RecordEpisodeStatistics(
        gymnasium.make(
            "formation_env/Follower-v0", scenario="paper_b_mu07", formation_broken_distance=1e-3
        )  # fmt: skip
    )
    env.reset(seed=0)
    *_, info = env.step(np.zeros(2))
    assert "episode" in info
    with pytest.warns(UserWarning, match="after the episode ended"):
        env.step(np.zeros(2))  # the wrapper asserts "episode" is not in a fresh info
