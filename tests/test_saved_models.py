"""Saved models fail loudly: every missing, damaged or disagreeing file is one ModelFileError
naming the file, at load; a plain SB3 zip trained elsewhere loads and acts."""

import json
import shutil

import gymnasium
import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import agents
import formation_env  # noqa: F401 (registers Follower-v0)
from agents.model_files import ModelFileError
from agents.policy import Normalization
from formation_env import get_scenario
from train.evaluate import run_episodes

SCENARIO = "paper_b_mu07"
METADATA = {"algo": "ppo", "action_type": "torque", "slip_signals": False,
            "true_mu": False, "residual": None}  # fmt: skip


def _env():
    return gymnasium.make("formation_env/Follower-v0", scenario=SCENARIO)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A model saved by agents.save with normalisation, and a plain SB3 zip with an
    rl_zoo3-style vecnormalize.pkl beside it."""
    folder = tmp_path_factory.mktemp("models")
    model = PPO("MlpPolicy", _env(), n_steps=64, seed=0, device="cpu")
    size = model.observation_space.shape[0]
    stats = Normalization(np.linspace(-1, 1, size), np.linspace(0.5, 2.0, size))
    ours = agents.save(model, folder / "ours" / "model", METADATA, stats)
    venv = VecNormalize(DummyVecEnv([_env]), norm_reward=False)
    plain = PPO("MlpPolicy", venv, n_steps=64, seed=1, device="cpu")
    plain.learn(64)
    (folder / "plain").mkdir()
    plain.save(folder / "plain" / "best_model.zip")
    venv.save(str(folder / "plain" / "vecnormalize.pkl"))
    return ours, folder / "plain" / "best_model.zip", plain, venv


def _copy(path, tmp_path):
    target = tmp_path / path.name
    for source in path.parent.glob(path.stem + ".*"):
        shutil.copy(source, tmp_path / source.name)
    return target


def test_a_model_with_its_sidecars_loads_and_records_its_normalisation(saved):
    ours, *_ = saved
    policy = agents.load(ours)
    assert policy.normalization is not None
    assert json.loads(ours.with_suffix(".policy.json").read_text())["normalize_observations"]


def test_missing_statistics_of_a_normalised_model_is_an_error(saved, tmp_path):
    model = _copy(saved[0], tmp_path)
    model.with_suffix(".normalization.npz").unlink()
    with pytest.raises(ModelFileError, match=r"model\.normalization\.npz: is missing"):
        agents.load(model)


def test_a_truncated_zip_is_one_clear_error(saved, tmp_path):
    model = _copy(saved[0], tmp_path)
    data = model.read_bytes()
    model.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match=r"model\.zip: not a readable Stable-Baselines3"):
        agents.load(model)


def test_a_truncated_sidecar_is_one_clear_error(saved, tmp_path):
    model = _copy(saved[0], tmp_path)
    info = model.with_suffix(".policy.json")
    info.write_text(info.read_text()[:20])
    with pytest.raises(ModelFileError, match=r"model\.policy\.json: is not valid JSON"):
        agents.load(model)


def test_a_sidecar_naming_another_algorithm_is_refused(saved, tmp_path):
    model = _copy(saved[0], tmp_path)
    info = model.with_suffix(".policy.json")
    info.write_text(json.dumps({**json.loads(info.read_text()), "algo": "sac"}))
    with pytest.raises(ModelFileError, match=r"json: says algo 'sac'; model\.zip holds ppo"):
        agents.load(model)


def test_statistics_of_another_size_are_refused_at_load(saved, tmp_path):
    model = _copy(saved[0], tmp_path)
    Normalization(np.zeros(3), np.ones(3)).save(model.with_suffix(".normalization.npz"))
    with pytest.raises(ModelFileError, match=r"shape \(3,\).*observations of \d+ entries"):
        agents.load(model)


def test_a_sidecar_with_other_observation_options_is_refused_at_load(saved, tmp_path):
    model = _copy(saved[0], tmp_path)
    info = model.with_suffix(".policy.json")
    info.write_text(json.dumps({**json.loads(info.read_text()), "slip_signals": True}))
    with pytest.raises(ModelFileError, match="model takes observations of shape"):
        agents.load(model)


def test_a_plain_sb3_zip_loads_with_its_vecnormalize_and_acts_as_in_the_env(saved):
    _, plain_path, plain, venv = saved
    policy = agents.load(plain_path)
    assert policy.metadata["source"] == "plain Stable-Baselines3 zip"
    assert np.allclose(policy.normalization.mean, venv.obs_rms.mean)
    # the same action as SB3's own predict on the env's (normalised) observation
    env = _env()
    observation, _ = env.reset(seed=5)
    expected, _ = plain.predict(venv.normalize_obs(observation), deterministic=True)
    episodes = env.unwrapped.episodes
    torque = policy.act(episodes.view)[0, env.unwrapped.follower]
    assert np.allclose(torque / episodes.scenario.robot.torque_max,
                       np.clip(expected, -1, 1), atol=1e-5)  # fmt: skip
    metrics = run_episodes(policy, get_scenario(SCENARIO), episodes=2, seed=20_000)
    assert np.isfinite(metrics["procrustes_mean"]).all()


def test_a_plain_zip_with_other_options_says_what_to_pass(saved, tmp_path):
    _, plain_path, *_ = saved
    with pytest.raises(ModelFileError, match="options="):
        agents.load(plain_path, options={"slip_signals": True})
    with pytest.raises(ValueError, match="unknown option"):
        agents.load(plain_path, options={"frameskip": 2})


def test_a_plain_sac_zip_is_recognised(tmp_path):
    model = SAC("MlpPolicy", _env(), buffer_size=100, learning_starts=10, device="cpu")
    model.save(tmp_path / "sac.zip")
    assert agents.load(tmp_path / "sac.zip").model.__class__ is SAC


def test_rl_zoo3s_layout_is_found_and_a_missing_one_is_said(saved, tmp_path):
    _, plain_path, _, venv = saved
    run = tmp_path / "run"
    (run / "formation_env" / "Follower-v0").mkdir(parents=True)
    shutil.copy(plain_path, run / "best_model.zip")
    shutil.copy(plain_path.parent / "vecnormalize.pkl",
                run / "formation_env" / "Follower-v0" / "vecnormalize.pkl")  # fmt: skip
    policy = agents.load(run / "best_model.zip")
    assert np.allclose(policy.normalization.mean, venv.obs_rms.mean)
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(plain_path, alone / "model.zip")
    with pytest.warns(UserWarning, match="without observation statistics"):
        assert agents.load(alone / "model.zip").normalization is None
    (run / "other").mkdir()
    shutil.copy(plain_path.parent / "vecnormalize.pkl", run / "other" / "vecnormalize.pkl")
    with pytest.raises(ModelFileError, match="several vecnormalize.pkl"):
        agents.load(run / "best_model.zip")
