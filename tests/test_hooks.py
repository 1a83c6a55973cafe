"""User hooks: extra observation entries and reward terms, numpy and compiled (fused)."""

import numpy as np
import pytest

from formation_env import make_vec_env, parallel_env
from formation_env.episode import reward_terms_of
from formation_env.hook_examples import COMPILED, NUMPY, own_motion, spin, spin_compiled
from formation_env.hooks import ObservationTerm, RewardTerm

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


def speed_error(view):
    """(B, F, 1) own forward speed minus the leader's desired speed, m/s."""
    return (view.forward_speed[:, 1:] - view.leader_speed[:, None])[..., None]


def _run(steps=30, **options):
    env = parallel_env("paper_b_mu07", **FAST, **options)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    rows = [(obs, None, None)]
    for _ in range(steps):
        obs, rewards, _, _, infos = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        rows.append((obs, rewards, infos))
    return env, rows


def test_numpy_hooks_append_entries_and_add_reward_terms():
    _, base = _run()
    env, hooked = _run(
        extra_observations=(ObservationTerm("speed_error", speed_error, unit="m/s"),),
        extra_rewards=(RewardTerm("spin", spin),),
    )
    names = [f.name for f in env.episodes.fields]
    assert names[-1] == "speed_error" and len(names) == 20
    assert env.observation_space("follower_0").shape == (20,)
    view = env.episodes.view
    for (obs_b, rew_b, info_b), (obs_h, rew_h, info_h) in zip(base, hooked, strict=True):
        for agent in env.possible_agents:
            np.testing.assert_array_equal(obs_h[agent][:-1], obs_b[agent])  # built-ins unchanged
            if rew_b is None:
                continue
            term = info_h[agent]["reward_spin"]
            assert term <= 0.0
            assert rew_h[agent] == pytest.approx(rew_b[agent] + term, abs=1e-12)
            names = set(reward_terms_of(info_h[agent]))
            assert names == {*reward_terms_of(info_b[agent]), "spin"}
    last = hooked[-1][0]
    for j, agent in enumerate(env.possible_agents):  # the entry is what the hook computes
        expected = view.forward_speed[0, j + 1] - view.leader_speed[0]
        assert last[agent][-1] == pytest.approx(expected, rel=1e-6)
        assert hooked[-1][2][agent]["reward_spin"] == pytest.approx(
            -0.1 * abs(view.turn_rate[0, j + 1])
        )


@pytest.mark.parametrize(
    "options",
    [{}, {"team_reward": True}, {"residual": "lpsi_io"}, {"observation_noise": 0.1},
     {"observation_delay": 2}],
)  # fmt: skip
def test_compiled_hooks_fuse_and_equal_their_numpy_twins(options):
    _, py = _run(**NUMPY, **options)
    env, fused = _run(**COMPILED, **options)
    assert env.episodes._fused is not None
    assert [f.name for f in env.episodes.fields][-2:] == ["own_motion_0", "own_motion_1"]
    for (obs_p, rew_p, _), (obs_f, rew_f, _) in zip(py, fused, strict=True):
        for agent in env.possible_agents:
            np.testing.assert_array_equal(obs_f[agent], obs_p[agent])
            if rew_p is not None:
                assert rew_f[agent] == pytest.approx(rew_p[agent], rel=1e-15, abs=1e-15)
    # a compiled term mixed with a numpy one keeps the order the user gave
    mixed = (ObservationTerm("speed_error", speed_error), COMPILED["extra_observations"][0])
    env = parallel_env("paper_b_mu07", extra_observations=mixed)
    obs, _ = env.reset(seed=0)
    view = env.episodes.view
    np.testing.assert_allclose(
        obs["follower_1"][-3:],
        [view.forward_speed[0, 2] - view.leader_speed[0], *own_motion(view)[0, 1]],
        rtol=1e-6,
    )


def test_team_reward_adds_the_mean_of_the_extra_terms():
    env, rows = _run(steps=5, team_reward=True, extra_rewards=(RewardTerm("spin", spin),))
    _, rewards, infos = rows[-1]
    values = list(rewards.values())
    assert values[0] == pytest.approx(values[1])
    totals = [sum(reward_terms_of(infos[a]).values()) for a in env.possible_agents]
    assert values[0] == pytest.approx(np.mean(totals))


def test_hooks_work_with_residual_noise_and_learners_subset():
    from formation_env.single import FollowerEnv

    term = ObservationTerm("speed_error", speed_error)
    env = FollowerEnv("paper_b_mu07", follower=1, extra_observations=(term,), **FAST)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (20,)
    view = env.episodes.view
    assert obs[-1] == pytest.approx(view.forward_speed[0, 2] - view.leader_speed[0], rel=1e-6)
    _, rows = _run(steps=3, residual="lpsi_io", observation_noise=0.01, extra_observations=(term,))
    assert rows[-1][0]["follower_0"].shape == (22,)


def test_bad_hooks_are_named():
    with pytest.raises(ValueError, match="returned shape"):
        parallel_env("paper_b_mu07", extra_observations=(ObservationTerm("x", spin),)).reset()
    with pytest.raises(ValueError, match="used twice or built in"):
        parallel_env("paper_b_mu07", extra_rewards=(RewardTerm("effort", spin),))
    with pytest.raises(ValueError, match="used twice or built in"):
        parallel_env("paper_b_mu07", extra_observations=(ObservationTerm("distance", spin),))
    with pytest.raises(ValueError, match="needs a numba"):
        RewardTerm("spin", spin, compiled=True)
    with pytest.raises(ValueError, match="not callable"):
        RewardTerm("spin", 3.0)
    with pytest.raises(ValueError, match="ObservationTerm.size"):
        ObservationTerm("x", spin, size=0)
    with pytest.raises(ValueError, match="is not a RewardTerm"):
        parallel_env("paper_b_mu07", extra_rewards=(spin,))
    two = (RewardTerm("a", spin_compiled, True), RewardTerm("b", spin_compiled, True))
    with pytest.raises(ValueError, match="at most one compiled"):
        parallel_env("paper_b_mu07", extra_rewards=two)


def test_compiled_constants_cannot_be_changed_after_construction():
    venv = make_vec_env("paper_b_mu07", num_formations=2)
    with pytest.raises(AttributeError, match="fixed when the environment is built"):
        venv.set_attr("config", None)
    env = parallel_env("paper_b_mu07")
    with pytest.raises(AttributeError, match="config"):
        env.episodes.config = None
    env.episodes.user_note = "free"  # an attribute the compiled step does not use
    assert venv.get_attr("batch_size") == [2] * venv.num_envs


def test_ppo_trains_on_a_hooked_observation_and_reward():
    import stable_baselines3 as sb3

    venv = make_vec_env(
        "paper_b_mu07",
        num_formations=4,
        seed=0,
        action_type="unicycle",
        extra_observations=(ObservationTerm("speed_error", speed_error),),
        extra_rewards=(RewardTerm("spin", spin),),
        **FAST,
    )
    model = sb3.PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=1, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=4096)
    assert model.num_timesteps >= 4096
    assert model.observation_space.shape == (20,)
    after = list(model.policy.parameters())
    changed = [not np.allclose(a, b.detach()) for a, b in zip(before, after, strict=True)]
    assert any(changed)
    assert "spin" in venv.last_info["reward_terms"]
    # the learned policy builds the same observation from the view, hook included
    from agents.policy import LearnedPolicy

    term = ObservationTerm("speed_error", speed_error)
    policy = LearnedPolicy(model, {"action_type": "unicycle"}, extra_observations=(term,))
    observations = venv.reset()
    expected, _ = model.predict(observations, deterministic=True)
    normalized = policy.normalized_actions(venv.episodes.view)
    np.testing.assert_allclose(normalized.reshape(-1, 2), np.clip(expected, -1, 1), atol=1e-6)
    with pytest.raises(ValueError, match="takes observations of shape"):
        LearnedPolicy(model, {"action_type": "unicycle"})  # the hook's entry forgotten
    trained = {
        "action_type": "unicycle",
        "observation_fields": [f.name for f in venv.episodes.fields],
    }
    with pytest.raises(ValueError, match="missing \\['speed_error'\\]"):
        LearnedPolicy(model, {**trained, "slip_signals": True}, extra_observations=())
    with pytest.raises(ValueError, match="numpy twin"):
        LearnedPolicy(model, {"action_type": "unicycle"}, extra_observations=(
            ObservationTerm("s", spin_compiled, compiled=True),))  # fmt: skip


def test_formation_train_refuses_hooks_it_cannot_record(tmp_path):
    from train.config import TrainConfig
    from train.run import train

    config = TrainConfig.from_dict({"out": str(tmp_path), "env": dict(NUMPY)})
    with pytest.raises(ValueError, match="cannot record"):
        train(config)
