"""The learners' μ observations: ``true_mu`` (privileged, renamed from ``mu_estimate``, whose
old name still works) and ``estimated_mu`` (each follower's own online estimator)."""

import numpy as np
import pytest

from agents.policy import LearnedPolicy
from formation_env import get_scenario, parallel_env
from formation_env.episode import EnvConfig, FormationEpisodes
from train.es import ESConfig, training_families


def test_the_old_name_still_appends_the_true_mu_with_a_warning():
    with pytest.warns(FutureWarning, match="renamed true_mu"):
        config = EnvConfig(mu_estimate=True)
    assert config.true_mu and config.mu_estimate is None
    with pytest.warns(FutureWarning):
        env = parallel_env("paper_b_mu03", mu_estimate=True)
    observations, _ = env.reset(seed=0)
    assert observations["follower_0"][-1] == pytest.approx(0.3)


def _driven(scenario, seed=1, steps=500):
    config = EnvConfig(estimated_mu=True, true_mu=True, residual="lpsi_io")
    run = FormationEpisodes(get_scenario(scenario), 4, config)
    first = run.reset(seed=seed)
    names = [f.name for f in run.fields]
    assert names[-3:] == ["residual_action_0", "residual_action_1", "estimated_mu"]
    for _ in range(steps):
        result = run.step(np.zeros((4, 2, 2)))
    return run, first, result.observations, names


def test_the_estimated_mu_converges_on_slippery_ground_from_its_prior():
    run, first, last, names = _driven("paper_b_mu03")
    estimated, true = names.index("estimated_mu"), names.index("true_mu")
    np.testing.assert_allclose(first[..., estimated], 0.5)  # the estimator's prior
    np.testing.assert_allclose(last[..., true], 0.3, rtol=1e-6)
    assert np.abs(last[..., estimated] - 0.3).max() < 0.1  # 10 s of paper B's L at 50 Hz
    again = _driven("paper_b_mu03")[2]
    np.testing.assert_array_equal(last, again)  # seeded by reset


def test_estimated_mu_needs_the_slip_plant_and_is_refused_by_paired_training():
    with pytest.raises(ValueError, match="estimated_mu needs the 'slip' plant"):
        FormationEpisodes(get_scenario("paper_b_no_slip"), 1, EnvConfig(estimated_mu=True))
    config = ESConfig.from_dict({"env": {"residual": "lpsi_kinematic", "estimated_mu": True}})
    with pytest.raises(ValueError, match="estimated_mu"):
        training_families(config)


class _Zero:
    def __init__(self, size):
        self.observation_space = type("Box", (), {"shape": (size,)})()
        self.seen = None

    def predict(self, observations, deterministic=True):
        self.seen = observations
        return np.zeros((observations.shape[0], 2)), None


def test_a_learned_policy_trained_on_the_estimate_runs_its_own_estimator():
    episodes = FormationEpisodes(get_scenario("paper_b_mu03"), 2, EnvConfig(estimated_mu=True))
    episodes.reset(seed=0)
    model = _Zero(episodes.observation_size)
    fields = [f.name for f in episodes.fields]
    metadata = {"action_type": "torque", "estimated_mu": True, "observation_fields": fields}
    policy = LearnedPolicy(model, metadata)
    assert policy.plants == ("slip",) and policy.stochastic
    policy.reset(episodes.view)
    assert policy.act(episodes.view).shape == (2, 2, 2)
    assert model.seen[:, -1] == pytest.approx(0.5)  # the estimator's prior, as the env's


def test_a_model_saved_with_the_old_name_still_loads():
    fields = [f.name for f in FormationEpisodes(get_scenario("paper_b_mu03"), 1,
                                                EnvConfig(true_mu=True)).fields]  # fmt: skip
    old_fields = ["mu_estimate" if f == "true_mu" else f for f in fields]
    metadata = {"action_type": "torque", "mu_estimate": True, "observation_fields": old_fields}
    with pytest.warns(FutureWarning, match="now named true_mu"):
        old = LearnedPolicy(_Zero(len(fields)), metadata)
    assert list(old.fields) == fields and old.metadata["true_mu"]
