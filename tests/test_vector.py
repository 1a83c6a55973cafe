"""The SB3 VecEnv face: auto-reset semantics exactly as SB3 documents, seeding, parity with
the parallel env, PPO runs."""

import numpy as np
import pytest

from formation_env import TERMINATION_NAMES, make_vec_env, parallel_env
from formation_env.params import MASS

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


def _fault(venv, formation):
    """A numerical fault in one formation: its next step diverges (termination)."""
    venv.episodes.sim.params[formation, 1, MASS] = np.nan


def _heal(venv, formation):
    venv.episodes.sim.params[formation, 1, MASS] = venv.scenario.robot.mass


def test_time_out_and_termination_in_the_same_step_and_other_formations_untouched():
    venv = make_vec_env("paper_b_mu07", num_formations=3, seed=0, episode_length=0.1, **FAST)
    obs = venv.reset()  # 5 steps per episode, 2 followers: slots 0-1, 2-3, 4-5
    zeros = np.zeros((venv.num_envs, 2))
    for _ in range(2):
        obs, _, dones, _ = venv.step(zeros)
    _fault(venv, 2)  # formation 2 terminates at step 3 and restarts
    obs, _, dones, infos = venv.step(zeros)
    assert dones.tolist() == [False, False, False, False, True, True]
    assert infos[4]["TimeLimit.truncated"] is False and infos[4]["termination"] == 1  # diverged
    _heal(venv, 2)
    assert venv.episodes.sim.steps.tolist() == [3, 3, 0]
    obs, _, dones, _ = venv.step(zeros)  # step 4
    _fault(venv, 1)  # formation 1 terminates at step 5, when formation 0 times out
    before = obs.copy()
    obs, rewards, dones, infos = venv.step(zeros)
    assert dones.tolist() == [True, True, True, True, False, False]
    assert [infos[k]["TimeLimit.truncated"] for k in range(4)] == [True, True, False, False]
    assert [TERMINATION_NAMES[infos[k]["termination"]] for k in range(4)] == [
        "none",
        "none",
        "diverged",
        "diverged",
    ]
    for k in range(4):
        terminal = infos[k]["terminal_observation"]
        assert terminal.shape == venv.observation_space.shape
        assert not np.array_equal(terminal, obs[k])  # the returned obs is the reset one
    for k in (4, 5):
        assert "terminal_observation" not in infos[k] and "TimeLimit.truncated" not in infos[k]
    assert venv.episodes.sim.steps.tolist() == [0, 0, 2]
    # the reset observation is the first observation of a fresh episode
    fresh = make_vec_env("paper_b_mu07", num_formations=1, episode_length=0.1, **FAST).reset()
    np.testing.assert_allclose(obs[:2], fresh, atol=1e-6)
    assert np.isfinite(before).all() and np.isfinite(rewards).all()


def test_terminal_observation_is_the_last_observation_of_the_episode():
    """A twin with a longer episode takes the same 5 steps without resetting: its 5th
    observation is what the 5-step episode must report as terminal."""
    venv = make_vec_env("paper_b_mu07", num_formations=1, episode_length=0.1, **FAST)
    twin = make_vec_env("paper_b_mu07", num_formations=1, episode_length=10.0, **FAST)
    venv.reset()
    twin.reset()
    action = np.full((2, 2), 0.3)
    for _ in range(5):
        expected, *_ = twin.step(action)
        obs, _, dones, infos = venv.step(action)
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)
    for j in range(2):
        np.testing.assert_array_equal(infos[j]["terminal_observation"], expected[j])
    assert not np.array_equal(obs, expected)


def test_seed_makes_resets_reproducible_and_differs_between_seeds():
    def first(seed):
        venv = make_vec_env("random", num_formations=4)
        venv.seed(seed)
        return venv.reset()

    assert np.array_equal(first(3), first(3))
    assert not np.array_equal(first(3), first(4))


def test_vec_env_and_parallel_env_give_the_same_transitions():
    venv = make_vec_env("random", num_formations=1)
    penv = parallel_env("random")
    venv.seed(9)
    vobs = venv.reset()
    pobs, _ = penv.reset(seed=9)
    rng = np.random.default_rng(0)
    for _ in range(30):
        np.testing.assert_array_equal(vobs, np.stack([pobs[a] for a in penv.possible_agents]))
        actions = rng.uniform(-1, 1, (2, 2))
        vobs, vrew, vdone, _ = venv.step(actions)
        pobs, prew, *_ = penv.step({a: actions[j] for j, a in enumerate(penv.possible_agents)})
        np.testing.assert_allclose(vrew, [prew[a] for a in penv.possible_agents], rtol=1e-6)


def test_batched_step_info_carries_the_reward_terms():
    venv = make_vec_env("paper_b_mu07", num_formations=2, **FAST)
    venv.reset()
    _, rewards, _, infos = venv.step(np.full((4, 2), 0.5))
    terms = venv.last_info["reward_terms"]
    assert set(terms) == {"procrustes", "distance", "bearing", "effort", "termination"}
    np.testing.assert_allclose(rewards, sum(terms.values()).reshape(-1), rtol=1e-6)
    assert infos[0]["procrustes"] == pytest.approx(venv.last_info["procrustes"][0])


def test_attributes_and_methods():
    venv = make_vec_env("paper_b_mu07", num_formations=2, **FAST)
    assert venv.get_attr("num_followers") == [2] * 4
    assert venv.get_attr("render_mode", indices=[0]) == [None]
    venv.set_attr("tag", "run-1")  # a free attribute of the shared episodes object
    assert venv.get_attr("tag", indices=[1]) == ["run-1"]
    with pytest.raises(AttributeError, match="fixed when the environment is built"):
        venv.set_attr("observation_size", 16)  # the compiled step's size: would be a silent no-op
    assert venv.env_method("check_actions", np.zeros((2, 2, 2)), indices=0)[0].shape == (2, 2, 2)
    assert venv.env_is_wrapped(object) == [False] * 4
    with pytest.raises(ValueError, match="actions shape"):
        venv.step_async(np.zeros((3, 2)))


def test_ppo_learns_a_few_steps_with_a_seed():
    from stable_baselines3 import PPO

    venv = make_vec_env("random", num_formations=4, seed=0)
    model = PPO("MlpPolicy", venv, seed=0, n_steps=32, batch_size=64, n_epochs=1, verbose=0)
    model.learn(256)
    assert model.num_timesteps >= 256
