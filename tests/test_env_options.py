"""Environment options used by training: residual learning, actuation delay, path family."""

import numpy as np
import pytest

import baselines
from baselines.rollout import rollout
from formation_env.episode import EnvConfig, FormationEpisodes
from formation_env.presets import get

FAST = get("paper_b_mu07").replace(sim={"physics_dt": 1e-3, "control_dt": 0.02})


def test_zero_residual_reproduces_its_baseline():
    episodes = FormationEpisodes(FAST, batch_size=2, config=EnvConfig(residual="lpsi_io"))
    episodes.reset(seed=3)
    assert episodes.action_type == "torque"
    steps = 60
    for _ in range(steps):
        result = episodes.step(np.zeros((2, 2, 2)))
    reference = rollout(
        FAST,
        baselines.make(FAST.leader_policy, scenario=FAST),
        baselines.make("lpsi_io"),
        batch_size=2,
        steps=steps,
    )
    np.testing.assert_allclose(result.info["procrustes"], reference.procrustes[-1], rtol=1e-9)
    assert result.info["procrustes"].max() > 0.05  # a non-trivial trajectory was compared


def test_residual_action_type_must_match():
    with pytest.raises(ValueError, match="residual baseline 'itvsmc'"):
        FormationEpisodes(FAST, config=EnvConfig(residual="itvsmc", action_type="torque"))
    with pytest.raises(ValueError, match="unknown baseline"):
        FormationEpisodes(FAST, config=EnvConfig(residual="nope"))


def test_actuation_delay_shifts_the_commands():
    delay = 2
    episodes = FormationEpisodes(FAST, batch_size=1, config=EnvConfig(action_delay=delay))
    episodes.reset(seed=0)
    sent = [np.full((1, 2, 2), 0.1 * (k + 1)) for k in range(6)]
    applied = []
    for action in sent:
        episodes.step(action)
        applied.append(episodes.sim.last_action[0, 1:].copy() / FAST.robot.torque_max)
    for k, got in enumerate(applied):
        np.testing.assert_allclose(got, sent[max(k - delay, 0)][0], atol=1e-12)
    episodes.reset(mask=np.array([True]))  # the delay line refills with the next first command
    episodes.step(np.full((1, 2, 2), -0.5))
    np.testing.assert_allclose(episodes.sim.last_action[0, 1:] / FAST.robot.torque_max, -0.5)
    with pytest.raises(ValueError, match="EnvConfig.action_delay"):
        EnvConfig(action_delay=-1)


def test_residual_scale_bounds_the_learners_share():
    config = EnvConfig(residual="lpsi_io", residual_scale=0.25)
    episodes = FormationEpisodes(FAST, batch_size=1, config=config)
    episodes.reset(seed=0)
    base = episodes._base_action.copy()
    episodes.step(np.full((1, 2, 2), 1.0))
    expected = np.clip(base + 0.25 * FAST.robot.torque_max, -10.0, 10.0)
    np.testing.assert_allclose(episodes.sim.last_action[0, 1:], expected[0], atol=1e-12)
    with pytest.raises(ValueError, match="EnvConfig.residual_scale"):
        EnvConfig(residual_scale=0.0)
