"""Model mismatch as scenario data: what the model-based laws are told differs from the plant."""

import numpy as np
import pytest

import baselines
from baselines.rollout import rollout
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
    # a law that uses no model drives the same; a model-based one does not
    for name, same in (("lpsi_kinematic", True), ("lpsi_io", False)):
        runs = [rollout(s, baselines.make("leader_io", scenario=s), baselines.make(name),
                        steps=100) for s in (base, told)]  # fmt: skip
        assert np.array_equal(runs[0].position, runs[1].position) == same, name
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
