"""Each model-based law gives its designed error dynamics on its own model (fitted decay
rates), the first-order kinematic law gives ż = ν exactly, and plant mismatches raise."""

import math

import numpy as np
import pytest

import baselines
from baselines.rollout import rollout
from formation_env import BatchSim, FollowerStart, Friction, SimParams, get_scenario
from formation_env.observe import formation_view

SLOW_POLE = 1.0 - math.sqrt(0.5)  # s² + 2 s + 0.5 (and its product with s + 100)


def _straight(plant: str, mu: float = 0.7):
    return get_scenario("paper_b_mu07").replace(
        plant=plant,
        friction=Friction(mu=mu),
        path={"name": "straight"},
        leader_start=(0.0, 1.0, 0.0),  # 1 m left of the path
        follower_start=(FollowerStart(x=-4.5, y=4.0), FollowerStart(x=-3.0, y=-4.0)),
        episode_length=12.0,
    )


def _decay_rate(t, values, start=4.0):
    keep = t >= start
    return -np.polyfit(t[keep], np.log(np.abs(values[keep])), 1)[0]


@pytest.mark.parametrize(
    "plant, leader, follower",
    [("rigid", "leader_io", "lpsi_io"), ("slip", "leader_slip", "lpsi_slip")],
)
def test_io_laws_give_the_designed_error_decay(plant, leader, follower):
    scenario = _straight(plant)
    lateral = []

    def hook(view, sim):
        lateral.append(view.look_ahead[0, 0, 1])

    trajectory = rollout(
        scenario, baselines.make(leader, scenario=scenario), baselines.make(follower), hook=hook
    )
    t = trajectory.time
    lateral = np.array([trajectory.look_ahead[0, 0, 0, 1], *lateral])  # h1 on the line y = 0
    assert abs(lateral[0]) > 0.5
    assert _decay_rate(t, lateral) == pytest.approx(SLOW_POLE, rel=0.03)
    for j in range(2):
        error = trajectory.distance[:, 0, j] - scenario.desired_distance[j]
        assert abs(error[0]) > 0.05
        assert _decay_rate(t, error) == pytest.approx(SLOW_POLE, rel=0.03)


def test_lpsi_kinematic_makes_z_dot_equal_nu():
    scenario = get_scenario("paper_a_case1").replace(
        sim=SimParams(physics_dt=1e-5, control_dt=1e-5)
    )
    sim = BatchSim(scenario)
    policy = baselines.make("lpsi_kinematic", distance_gain=0.2, bearing_gain=0.4)
    leader = np.array([0.6, 0.1])
    actions = np.zeros((1, 4, 2))
    actions[0, 0] = leader
    sim.step(actions)  # the leader's command is now measured
    view = formation_view(sim)
    policy.reset(view)
    actions[0, 1:] = policy.act(view)[0]
    assert np.all(np.abs(actions[0, 1:]) < [3.0, 4.0])  # unsaturated, so ż = ν holds exactly
    z0 = np.stack([view.distance, view.bearing], -1)[0]
    sim.step(actions)
    after = formation_view(sim)
    z_dot = (np.stack([after.distance, after.bearing], -1)[0] - z0) / 1e-5
    errors = z0 - np.stack([view.desired_distance, view.desired_bearing], -1)
    nu = -np.array([0.2, 0.4]) * errors
    np.testing.assert_allclose(z_dot, nu, rtol=1e-3, atol=1e-4)


@pytest.mark.parametrize(
    "name, plant", [("lpsi_slip", "rigid"), ("leader_slip", "rigid"), ("lpsi_io", "kinematic")]
)
def test_a_law_on_a_plant_it_cannot_drive_raises_naming_both(name, plant):
    scenario = get_scenario("paper_a_case1" if plant == "kinematic" else "paper_b_no_slip")
    policy = baselines.make(name, scenario=scenario) if "leader" in name else baselines.make(name)
    with pytest.raises(ValueError, match=f"{name}.*{plant}"):
        policy.reset(formation_view(BatchSim(scenario)))


def test_bad_gains_raise_naming_the_field():
    with pytest.raises(ValueError, match="stiffness"):
        baselines.make("lpsi_io", stiffness=-1.0)
    with pytest.raises(ValueError, match="unknown baseline"):
        baselines.make("pid")
