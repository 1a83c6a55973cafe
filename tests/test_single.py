"""The Gymnasium face: Follower-v0 passes Gymnasium's and SB3's checkers without warnings."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker

import formation_env  # noqa: F401 (registers formation_env/Follower-v0)
from formation_env.episode import reward_terms_of

KW = {"scenario": "paper_b_mu07", "sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


def test_gymnasium_check_env_without_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # The render check would open a 'human' window: there is no display here; rgb_array
        # frames are checked by the passive render checker below.
        check_env(gym.make("formation_env/Follower-v0", **KW).unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def test_rgb_array_render_passes_the_passive_checker():
    env = gym.make("formation_env/Follower-v0", render_mode="rgb_array", **KW)
    env.reset(seed=0)
    env_render_passive_checker(env.unwrapped)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


def test_sb3_check_env_without_warnings():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(gym.make("formation_env/Follower-v0", **KW).unwrapped)
    assert [str(w.message) for w in caught] == []


def test_the_other_followers_are_scripted_and_the_learner_is_the_one_asked_for():
    env = gym.make("formation_env/Follower-v0", follower=1, **KW).unwrapped
    obs, _ = env.reset(seed=0)
    view = env.episodes.view
    assert obs[0] == pytest.approx(view.distance[0, 1] - 5.0, abs=1e-5)
    assert env.episodes.sim.action_types == ("torque", "torque", "torque")
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert reward == pytest.approx(sum(reward_terms_of(info).values()))
    with pytest.raises(ValueError, match="follower"):
        gym.make("formation_env/Follower-v0", follower=2, **KW)


def test_same_seed_same_episode():
    def run(seed):
        env = gym.make("formation_env/Follower-v0", scenario="random")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(50):
            out.append(env.step(np.array([0.2, -0.1]))[0])
        return np.array(out)

    assert np.array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))
