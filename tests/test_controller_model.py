"""Model mismatch as scenario data: what the model-based laws are told differs from the plant."""

import numpy as np
import pytest

import baselines
from formation_env import BatchSim, Scenario, get_scenario
from formation_env.controller_model import ControllerModel
from formation_env.field_types import ScenarioError
from formation_env.observe import formation_view
from formation_env.params import TractionParams

MISMATCH = ControllerModel(mass_scale=1.2, inertia_scale=0.8, mu_scale=1.3,
                           traction=TractionParams(stiffness=8.0))  # fmt: skip


def test_the_view_carries_the_told_model_and_the_plant_keeps_its_own(tmp_path):
    base = get_scenario("paper_b_mu07")
    told = base.replace(controller_model=MISMATCH)
    view, plain = formation_view(BatchSim(told, 1, seed=0)), formation_view(BatchSim(base, 1, 0))
    assert view.robot.mass == pytest.approx(1.2 * base.robot.mass)
    assert view.robot.inertia == pytest.approx(0.8 * base.robot.inertia)
    assert view.traction.stiffness == 8.0
    np.testing.assert_allclose(view.mu, 1.3 * plain.mu)
    np.testing.assert_array_equal(view.position, plain.position)
    np.testing.assert_array_equal(view.motion, plain.motion)  # the buffer holds the truth
    # on the same state, a law that uses no model commands the same; model-based ones do not
    for name, same in (("lpsi_kinematic", True), ("lpsi_io", False), ("lpsi_slip", False)):
        law = baselines.make(name)
        assert np.array_equal(law.act(view), baselines.make(name).act(plain)) == same, name
    told.save(tmp_path / "told.yaml")
    assert Scenario.load(tmp_path / "told.yaml") == told


def test_the_default_tells_the_plant_itself():
    scenario = get_scenario("paper_b_mu03")
    assert scenario.controller_model.exact
    assert scenario.model_robot is scenario.robot and scenario.model_traction is scenario.traction


@pytest.mark.parametrize("field, value", [("mass_scale", 0.0), ("mu_scale", 50.0),
                                          ("inertia_scale", "big")])  # fmt: skip
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ScenarioError, match=field):
        get_scenario("paper_b_mu07").replace(controller_model={field: value})


def test_the_learners_see_the_true_mu_at_reset_and_after_a_step():
    from formation_env import parallel_env
    from formation_env.observe import observation_fields

    told = get_scenario("paper_b_mu07").replace(controller_model=ControllerModel(mu_scale=1.3))
    env = parallel_env(told, true_mu=True)
    observations, _ = env.reset(seed=0)
    index = [f.name for f in observation_fields(true_mu=True)].index("true_mu")
    agent = env.agents[0]
    seen = [observations[agent][index]]
    for _ in range(3):
        actions = {agent: np.zeros(2, dtype=np.float32) for agent in env.agents}
        observations = env.step(actions)[0]
        seen.append(observations[agent][index])
    np.testing.assert_allclose(seen, 0.7)
