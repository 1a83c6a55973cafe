"""The PettingZoo faces: API compliance for every plant and action type, truncation,
multi-step seed determinism, episode ends, bad input."""

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, state_test

import formation_env.pettingzoo_env as env_module
from formation_env import TERMINATION_NAMES
from formation_env.episode import reward_terms_of
from formation_env.pettingzoo_env import env, parallel_env

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}
COMBINATIONS = [
    ("paper_a_case1", "unicycle"),
    ("paper_b_no_slip", "torque"),
    ("paper_b_no_slip", "unicycle"),
    ("paper_b_mu07", "torque"),
    ("paper_b_mu07", "unicycle"),
]


@pytest.mark.parametrize("scenario, action_type", COMBINATIONS)
def test_parallel_api(scenario, action_type):
    parallel_api_test(parallel_env(scenario, action_type=action_type, **FAST), num_cycles=1000)


@pytest.mark.parametrize("scenario, action_type", COMBINATIONS)
def test_aec_api_and_state(scenario, action_type):
    api_test(env(scenario, action_type=action_type, **FAST), num_cycles=300)
    state_test(
        env(scenario, action_type=action_type, **FAST),
        parallel_env(scenario, action_type=action_type, **FAST),
    )


def test_max_cycles():
    max_cycles_test(env_module)


def test_truncation_at_exactly_the_episode_length():
    e = parallel_env("paper_b_mu07", episode_length=1.0, **FAST)  # 50 steps
    e.reset(seed=0)
    for step in range(1, 51):
        _, _, terminations, truncations, _ = e.step({a: np.zeros(2) for a in e.agents})
        assert not any(terminations.values())
        assert all(truncations.values()) == (step == 50)
    assert e.agents == []
    with pytest.warns(UserWarning, match="after the episode ended"):
        assert e.step({}) == ({}, {}, {}, {}, {})


def _trace(seed, steps=1000):
    e = parallel_env("random", formation_broken_distance=None, collision_radius=None)
    obs, _ = e.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs]
    for _ in range(steps):
        if not e.agents:
            obs, _ = e.reset()
        actions = {a: rng.uniform(-1, 1, 2) for a in e.agents}
        out.append(e.step(actions))
    return out


def _equal(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b


def test_the_librarys_seed_tests():
    from pettingzoo.test import parallel_seed_test, seed_test

    parallel_seed_test(lambda: parallel_env("random"), num_cycles=100)
    seed_test(lambda: env("random"), num_cycles=100)


def test_same_seed_same_transitions_over_1000_steps():
    assert _equal(_trace(5), _trace(5))


def test_different_seeds_give_different_randomised_scenarios():
    a, b = parallel_env("random"), parallel_env("random")
    a.reset(seed=1)
    b.reset(seed=2)
    assert not np.array_equal(a.state(), b.state())
    assert a.episodes.sim.base_mu[0] != b.episodes.sim.base_mu[0]


def test_terminating_early_never_pays():
    """The termination penalty: −w_p·D·(steps left), as if broken at D until the time limit."""
    e = parallel_env("paper_b_mu07", formation_broken_distance=0.5, **FAST)
    e.reset(seed=0)
    for _ in range(400):
        _, rewards, terminations, _, infos = e.step({a: np.ones(2) for a in e.agents})
        if any(terminations.values()):
            break
    assert TERMINATION_NAMES[infos["follower_0"]["termination"]] == "formation_broken"
    left = e.episodes.scenario.max_steps - e.episodes.sim.steps[0]
    assert left > 0
    for agent in e.possible_agents:
        assert infos[agent]["reward_termination"] == pytest.approx(-1.0 * 0.5 * left)
        assert rewards[agent] == pytest.approx(sum(reward_terms_of(infos[agent]).values()))


def test_rewards_are_the_sum_of_their_terms_and_non_positive():
    e = parallel_env("paper_b_mu07", **FAST)
    e.reset(seed=0)
    _, rewards, _, _, infos = e.step({a: np.array([0.3, -0.2]) for a in e.agents})
    for agent, reward in rewards.items():
        terms = reward_terms_of(infos[agent])
        assert reward == pytest.approx(sum(terms.values()))
        assert set(terms) == {"procrustes", "distance", "bearing", "effort", "termination"}
        assert terms["effort"] == pytest.approx(-0.01 * (0.3**2 + 0.2**2))
        assert terms["termination"] == 0.0
        assert reward <= 0
    team = parallel_env("paper_b_mu07", team_reward=True, **FAST)
    team.reset(seed=0)
    _, team_rewards, _, _, _ = team.step({a: np.array([0.3, -0.2]) for a in team.agents})
    assert team_rewards["follower_0"] == pytest.approx(np.mean(list(rewards.values())))


@pytest.mark.parametrize(
    "overrides, reason",
    [
        ({"formation_broken_distance": 0.1}, "formation_broken"),
        ({"collision_radius": 2.9}, "collision"),
    ],
)
def test_termination_reasons(overrides, reason):
    e = parallel_env("paper_b_mu07", **FAST, **overrides)
    e.reset(seed=0)
    _, _, terminations, truncations, infos = e.step({a: np.zeros(2) for a in e.agents})
    assert all(terminations.values()) and not any(truncations.values())
    assert TERMINATION_NAMES[infos["follower_0"]["termination"]] == reason
    assert e.agents == []


def test_divergence_terminates_with_finite_observations():
    from formation_env.params import MASS

    e = parallel_env("paper_b_mu07", **FAST)
    e.reset(seed=0)
    e.episodes.sim.params[0, 1, MASS] = np.nan  # a numerical fault
    obs, _, terminations, _, infos = e.step({a: np.zeros(2) for a in e.agents})
    assert infos["follower_0"]["termination"] == TERMINATION_NAMES.index("diverged")
    assert all(terminations.values())
    assert all(np.isfinite(o).all() for o in obs.values())


def test_nan_actions_raise_naming_the_agent_and_change_nothing():
    e = parallel_env("paper_b_mu07", **FAST)
    e.reset(seed=0)
    before = e.state()
    with pytest.raises(ValueError, match="follower_1"):
        e.step({"follower_0": np.zeros(2), "follower_1": np.array([np.nan, 0.0])})
    assert np.array_equal(e.state(), before)
    with pytest.raises(ValueError, match="follower_0 has shape"):
        e.step({"follower_0": np.zeros(3), "follower_1": np.zeros(2)})
    with pytest.raises(ValueError, match="follower_1 is not numeric"):
        e.step({"follower_0": np.zeros(2), "follower_1": np.array(["a", "b"])})
    assert np.array_equal(e.state(), before)
    with pytest.raises(ValueError, match="missing"):
        e.step({"follower_0": np.zeros(2)})


def test_out_of_range_actions_are_clipped():
    a, b = parallel_env("paper_b_mu07", **FAST), parallel_env("paper_b_mu07", **FAST)
    a.reset(seed=0)
    b.reset(seed=0)
    a.step({"follower_0": np.array([5.0, -7.0]), "follower_1": np.zeros(2)})
    b.step({"follower_0": np.array([1.0, -1.0]), "follower_1": np.zeros(2)})
    assert np.array_equal(a.state(), b.state())


def test_unknown_names_raise_listing_the_valid_ones():
    with pytest.raises(ValueError, match="valid presets"):
        parallel_env("paper_q")
    with pytest.raises(ValueError, match="valid env options"):
        parallel_env("paper_b_mu07", frobnicate=1)
    with pytest.raises(ValueError, match="kinematic"):
        parallel_env("paper_a_case1", action_type="torque")


def test_observation_table_matches_the_vector():
    from formation_env.observation_spec import block

    e = parallel_env("paper_b_mu07", slip_signals=True, true_mu=True, **FAST)
    obs, _ = e.reset(seed=0)
    assert obs["follower_0"].shape == (len(block(None)) + 4,)
    assert obs["follower_0"][-1] == pytest.approx(0.7)  # μ
    assert obs["follower_0"][0] == pytest.approx(e.episodes.view.distance[0, 0] - 5.0, abs=1e-6)


def test_observation_noise_and_delay_are_seeded():
    def first_steps(seed):
        e = parallel_env("paper_b_mu07", observation_noise=0.1, observation_delay=2, **FAST)
        out = [e.reset(seed=seed)[0]["follower_0"]]
        for _ in range(3):
            out.append(e.step({a: np.zeros(2) for a in e.agents})[0]["follower_0"])
        return np.array(out)

    a, b = first_steps(3), first_steps(3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, first_steps(4))


class _StubWindow:
    """Stands in for the matplotlib window on this headless machine (records the frames)."""

    shown: list = []

    def __init__(self, *args, **kwargs):
        pass

    def show(self, frame):
        _StubWindow.shown.append(frame)

    def close(self):
        pass


@pytest.mark.parametrize("scenario", ["paper_a_case1", "paper_b_mu07"])
def test_render_modes(scenario, monkeypatch):
    from pettingzoo.test import render_test

    import formation_env.render as render

    monkeypatch.setattr(render, "HumanWindow", _StubWindow)
    _StubWindow.shown = []
    render_test(lambda render_mode=None: env(scenario, render_mode=render_mode, **FAST))
    assert _StubWindow.shown and _StubWindow.shown[0].dtype == np.uint8


def test_human_mode_without_a_display_says_so(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    e = parallel_env("paper_b_mu07", render_mode="human", **FAST)
    e.reset(seed=0)
    with pytest.raises(RuntimeError, match="display"):
        e.render()
