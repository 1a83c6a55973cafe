"""An exported MLP follower (agents/exported.py): read and checked with numpy alone, loaded by
agents.load behind the same Policy as an SB3 model (no ray, no torch needed)."""

import json

import numpy as np
import pytest

import agents
from agents.exported import MLPModel
from agents.model_files import ModelFileError
from formation_env.episode import FormationEpisodes
from formation_env.presets import get as get_scenario

FIELDS = 22  # the observation with slip signals (the rllib defaults)


def _write(folder, inputs=FIELDS, algo="rllib_ppo"):
    rng = np.random.default_rng(0)
    model = MLPModel(
        [rng.normal(size=(8, inputs)), rng.normal(size=(2, 8))],
        [np.zeros(8), np.full(2, 0.1)],
        np.full(2, -0.5),
    )
    path = folder / "policy.npz"
    model.save(path)
    sidecar = {"algo": algo, "action_type": "unicycle", "slip_signals": True}
    (folder / "policy.policy.json").write_text(json.dumps(sidecar))
    return model, path


def test_the_mlp_is_tanh_layers_and_its_round_trip_is_exact(tmp_path):
    model, path = _write(tmp_path)
    x = np.random.default_rng(1).normal(size=(5, FIELDS))
    expected = np.tanh(x @ model.weights[0].T + model.biases[0]) @ model.weights[1].T + 0.1
    np.testing.assert_allclose(model.predict(x)[0], expected)
    np.testing.assert_array_equal(MLPModel.load(path).predict(x)[0], model.predict(x)[0])
    noisy, _ = model.predict(x, deterministic=False)
    assert not np.allclose(noisy, expected) and np.abs(noisy - expected).max() < 5


def test_agents_load_runs_an_export_on_the_env(tmp_path):
    model, _ = _write(tmp_path)
    policy = agents.load(tmp_path)  # the folder, as formation evaluate --policies runs/rllib
    assert policy.model.observation_space.shape == (FIELDS,)
    episodes = FormationEpisodes(get_scenario("random"), 2)
    episodes.reset(seed=0)
    policy.reset(episodes.view)
    actions = policy.act(episodes.view)
    assert actions.shape == (2, episodes.num_followers, 2) and np.isfinite(actions).all()


def test_broken_exports_are_named(tmp_path):
    _, path = _write(tmp_path, inputs=FIELDS + 1)
    with pytest.raises(ModelFileError, match=r"takes observations of shape \(23,\)"):
        agents.load(path)
    _, path = _write(tmp_path, algo="ppo")
    with pytest.raises(ModelFileError, match="says algo 'ppo'"):
        agents.load(path)
    (tmp_path / "policy.policy.json").unlink()
    with pytest.raises(ModelFileError, match="policy.policy.json: is missing"):
        agents.load(path)
    np.savez(tmp_path / "bad.npz", weight_0=np.zeros((8, 4)), bias_0=np.zeros(7), log_std=[0.0])
    with pytest.raises(ModelFileError, match=r"layer 0: weight \(8, 4\) and bias \(7,\)"):
        MLPModel.load(tmp_path / "bad.npz")
    np.savez(tmp_path / "nolog.npz", weight_0=np.zeros((2, 4)), bias_0=np.zeros(2))
    with pytest.raises(ModelFileError, match="lacks the array 'log_std'"):
        MLPModel.load(tmp_path / "nolog.npz")


def test_a_model_trained_on_normalised_inputs_needs_its_statistics(tmp_path):
    _write(tmp_path)
    sidecar = tmp_path / "policy.policy.json"
    sidecar.write_text(json.dumps({**json.loads(sidecar.read_text()),
                                   "normalize_observations": True}))  # fmt: skip
    with pytest.raises(ModelFileError, match="policy.normalization.npz: is missing"):
        agents.load(tmp_path / "policy.npz")
