"""The Gymnasium VectorEnv face over follower slots (what RLlib's env runners step)."""

import numpy as np
import pytest

from formation_env.slot_vector import make_slot_vector_env

# a short episode: 0.1 s at the preset's control_dt ends by the time limit within a few steps
SHORT = {"episode_length": 0.1, "formation_broken_distance": None, "collision_radius": None}


def test_next_step_autoreset_of_a_finished_formation():
    env = make_slot_vector_env("random", 3, **SHORT)
    steps = env.scenario.max_steps
    assert env.num_envs == 3 * env.followers
    env.reset(seed=1)
    actions = np.zeros((env.num_envs, 2))
    for t in range(steps):
        observations, rewards, terminated, truncated, infos = env.step(actions)
        assert infos == {}
        assert not terminated.any()
        assert truncated.all() == (t == steps - 1)  # every formation ends at the time limit
    # NEXT_STEP: the next call starts new episodes, reward 0, no end flags, fresh observations
    observations, rewards, terminated, truncated, _ = env.step(actions)
    assert not (terminated | truncated).any()
    assert (rewards == 0).all()
    assert env.episodes.sim.steps.max() == 0
    fresh = make_slot_vector_env("random", 3, **SHORT)
    first, _ = fresh.reset(seed=1)
    assert observations.shape == first.shape
    assert not np.allclose(observations, first)  # a new draw, not the first episode again
    # and the episode after it is stepped normally
    _, rewards, _, truncated, _ = env.step(actions)
    assert not truncated.any() and (rewards != 0).any()


def test_global_state_is_every_followers_observation_in_order_then_the_state():
    env = make_slot_vector_env("random", 2, global_state=True)
    local, _ = make_slot_vector_env("random", 2).reset(seed=4)
    observations, _ = env.reset(seed=4)
    n, f = env.local_size, env.followers
    state = env.episodes.sim.state.reshape(2, -1).astype(np.float32)  # parallel_env's state()
    assert env.state_size == state.shape[1] == 3 * 8  # 3 robots of the slip plant
    assert observations.shape == (2 * f, n * (1 + f) + env.state_size)
    np.testing.assert_array_equal(observations[:, :n], local)
    for slot in range(2 * f):
        formation = slot // f
        expected = local[formation * f : (formation + 1) * f].reshape(-1)
        np.testing.assert_array_equal(observations[slot, n : n * (1 + f)], expected)
        np.testing.assert_array_equal(observations[slot, n * (1 + f) :], state[formation])
    assert env.single_observation_space.contains(observations[0])


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="num_formations"):
        make_slot_vector_env("random", 0)
    env = make_slot_vector_env("random", 2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions shape \(3, 2\)"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(TypeError, match="options"):
        env.reset(options={"x": 1})
