"""A residual follower starts exactly as its baseline (the action-mean layer zeroed), through
the Python API and through `formation train`; its stochastic start stays near the baseline."""

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC, TD3
from test_training import EASY, _easy_config  # the easy kinematic task

import agents
import baselines
from agents.policy import LearnedPolicy
from formation_env import make_vec_env
from train.config import TrainConfig
from train.evaluate import run_episodes
from train.residual_start import start_at_baseline
from train.run import train

META = {"action_type": "unicycle", "residual": "lpsi_kinematic", "residual_scale": 1.0}


def _metrics(policy):
    return run_episodes(policy, EASY, episodes=8, seed=321)


@pytest.mark.parametrize("algo", [PPO, SAC, TD3])
def test_a_zeroed_residual_acts_exactly_as_its_baseline(algo):
    venv = make_vec_env(EASY, 4, seed=0, residual="lpsi_kinematic")
    model = algo("MlpPolicy", venv, device="cpu", seed=0, **({} if algo is PPO else
                 {"buffer_size": 100, "learning_starts": 10}))  # fmt: skip
    start_at_baseline(model)
    residual = LearnedPolicy(model, {**META, "algo": algo.__name__.lower()})
    expected = _metrics(baselines.make("lpsi_kinematic"))
    got = _metrics(residual)
    for key in ("procrustes_mean", "reward", "effort"):
        np.testing.assert_array_equal(got[key], expected[key], err_msg=key)


def test_sb3s_own_initialisation_is_not_exactly_the_baseline():
    venv = make_vec_env(EASY, 4, seed=0, residual="lpsi_kinematic")
    model = PPO("MlpPolicy", venv, device="cpu", seed=0)
    assert np.abs(model.policy.action_net.weight.detach().numpy()).max() > 0  # what we zero


def test_formation_train_starts_a_residual_at_its_baseline(tmp_path):
    """learning_rate 0: the run's model is its initialisation, which must be the baseline."""
    config = _easy_config(
        tmp_path,
        timesteps=240,
        env={"residual": "lpsi_kinematic"},
        hyperparameters=dict(n_steps=15, batch_size=60, learning_rate=0.0),
    )
    train(config)
    model = agents.load(tmp_path / "run" / "final_model.zip")
    got, expected = _metrics(model), _metrics(baselines.make("lpsi_kinematic"))
    np.testing.assert_array_equal(got["procrustes_mean"], expected["procrustes_mean"])
    with pytest.raises(ValueError, match="residual_start"):
        TrainConfig(residual_start="zero")
