"""Only real numbers reach the simulator; counts may be NumPy integers; dropped envs are freed."""

import gc
import weakref

import gymnasium
import numpy as np
import pytest

import formation_env  # noqa: F401 (registers Follower-v0)
from formation_env import make_vec_env, parallel_env
from formation_env.episode import ActionTypeError


@pytest.mark.parametrize("bad", [["0.1", "0.2"], np.array([0.1 + 1j, 0.2]), [object(), 1.0]])
def test_non_real_actions_are_refused_on_every_face(bad):
    env = parallel_env("paper_b_mu07")
    env.reset(seed=0)
    with pytest.raises(ActionTypeError, match="follower_1"):
        env.step({"follower_0": np.zeros(2), "follower_1": bad})
    single = gymnasium.make("formation_env/Follower-v0", scenario="paper_b_mu07")
    single.reset(seed=0)
    with pytest.raises(TypeError, match="real numbers"):
        single.step(bad)
    venv = make_vec_env("paper_b_mu07", num_formations=1)
    venv.reset()
    with pytest.raises(TypeError, match="real numbers"):
        venv.step(np.array([bad, bad]))
    assert env.episodes.sim.steps[0] == 0  # nothing was stepped


def test_step_needs_a_dict_of_actions():
    env = parallel_env("paper_b_mu07")
    env.reset(seed=0)
    with pytest.raises(TypeError, match="dict agent name"):
        env.step([np.zeros(2), np.zeros(2)])


def test_counts_accept_numpy_integers_not_booleans():
    assert make_vec_env("paper_b_mu07", num_formations=np.int64(3)).num_envs == 6
    with pytest.raises(ValueError, match="positive integer"):
        make_vec_env("paper_b_mu07", num_formations=True)


def test_dropped_envs_are_freed():
    refs = []
    for _ in range(4):
        env = parallel_env("paper_b_mu07")
        env.observation_space("follower_0")
        env.action_space("follower_1")
        assert env.observation_space("follower_0") is env.observation_space("follower_1")
        refs.append(weakref.ref(env))
        del env
    gc.collect()
    assert [r() for r in refs] == [None] * 4


def test_column_ordered_actions_score_like_c_ordered_ones():
    """The compiled step is typed for C-ordered actions once; a Fortran-ordered array must not
    be read with C strides (the effort term would be wrong)."""
    from formation_env.episode import FormationEpisodes
    from formation_env.presets import get

    episodes = FormationEpisodes(get("paper_b_mu07"), 3)
    episodes.reset(seed=0)
    episodes.step(np.zeros((3, 2, 2)))
    actions = np.asfortranarray(np.random.default_rng(0).uniform(-1, 1, (3, 2, 2)))
    result = episodes.step(actions)
    expected = -0.01 * (actions**2).sum(axis=-1)
    np.testing.assert_allclose(result.info["reward_terms"]["effort"], expected, rtol=1e-12)
    with pytest.raises(ValueError, match="distinct follower indices"):
        FormationEpisodes(get("paper_b_mu07"), 1, learners=[0, 0])
    with pytest.raises(ValueError):
        episodes.learners[0] = 1  # read-only: the compiled step indexes with it
