"""What a step leaves behind for the faces: the per-agent info dicts and the episodes' view
(built on its first read after a step)."""

import numpy as np
import pytest

from formation_env import parallel_env
from formation_env.episode import FormationEpisodes, follower_infos, resolve
from formation_env.hook_examples import spin
from formation_env.hooks import RewardTerm
from formation_env.observe import formation_view

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


def test_info_dicts_hold_each_agents_numbers_in_order():
    env = parallel_env("paper_b_mu07", extra_rewards=(RewardTerm("spin", spin),), **FAST)
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    episodes = env.episodes
    batch = rng.uniform(-1, 1, (1, episodes.num_followers, 2))
    info = episodes.step(batch, env.possible_agents).info
    infos = follower_infos(info)
    names = info["reward_terms"].names
    assert names[-1] == "spin"
    keys = ["procrustes", "distance_error", "bearing_error", "termination", "time"]
    keys += [f"reward_{name}" for name in names]
    for j, agent_info in enumerate(infos):
        assert list(agent_info) == keys
        expected = [info["procrustes"][0], info["distance_error"][0, j],
                    info["bearing_error"][0, j], info["termination"][0], info["time"][0],
                    *info["reward_terms"].array[0, j]]  # fmt: skip
        assert list(agent_info.values()) == [float(x) for x in expected]
        assert type(agent_info["termination"]) is int
        assert all(type(v) is float for k, v in agent_info.items() if k != "termination")
    # the face's infos are the same dicts, one per agent
    _, _, _, _, face_infos = env.step({a: np.zeros(2) for a in env.agents})
    assert list(face_infos) == env.possible_agents
    assert list(face_infos["follower_1"]) == keys


def _two(name):
    scenario, config = resolve(name, FAST)
    return scenario, 2, config


@pytest.mark.parametrize("scenario", ["paper_b_mu07", "paper_a_case1"])
def test_the_view_after_a_step_is_that_steps_snapshot(scenario):
    episodes = FormationEpisodes(*_two(scenario))
    episodes.reset(seed=0)
    actions = np.full((2, episodes.num_followers, 2), 0.3)
    episodes.step(actions)
    first = episodes.view
    assert episodes.view is first  # built once
    fresh = formation_view(episodes.sim)
    np.testing.assert_array_equal(first.motion, fresh.motion)
    np.testing.assert_array_equal(first.errors, fresh.errors)
    np.testing.assert_array_equal(first.time, episodes.sim.time)
    assert not first.motion.flags.writeable and not first.errors.flags.writeable
    held = first.motion.copy()
    episodes.step(actions)  # its view unread
    episodes.step(actions)
    second = episodes.view
    np.testing.assert_array_equal(second.time, episodes.sim.time)
    np.testing.assert_array_equal(second.motion, formation_view(episodes.sim).motion)
    np.testing.assert_array_equal(first.motion, held)  # the old snapshot unchanged
    assert first.time[0] < second.time[0]


def test_a_reset_after_an_unread_step_leaves_the_resets_view():
    episodes = FormationEpisodes(*_two("paper_b_mu07"))
    episodes.reset(seed=0)
    episodes.step(np.zeros((2, episodes.num_followers, 2)))
    episodes.reset(mask=np.array([True, False]))
    view = episodes.view
    np.testing.assert_array_equal(view.time, episodes.sim.time)
    assert view.time[0] == 0.0 and view.time[1] > 0.0
    np.testing.assert_array_equal(view.motion, formation_view(episodes.sim).motion)
    with pytest.raises(AttributeError, match="no attribute 'not_a_field'"):
        episodes.not_a_field  # noqa: B018
