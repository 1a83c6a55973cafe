"""Every baseline on every plant it claims, full randomised episodes: no NaN, no divergence;
and the registry lists every baseline with its role, action type, plants and model."""

import numpy as np
import pytest

import baselines
from baselines.rollout import rollout
from formation_env import get_scenario

LEADERS = ("kanayama", "leader_io", "leader_slip", "leader_speed_governor")
FOLLOWERS = (
    "lpsi_kinematic", "lpsi_io", "lpsi_slip", "lpsi_slip_estimated", "lpsi_slip_robust", "itvsmc",
    "smc",
)  # fmt: skip


def _claims(name):
    return (
        baselines.make(name, scenario=get_scenario("random"))
        if name in LEADERS
        else (baselines.make(name))
    )


COMBINATIONS = [
    (plant, leader, follower)
    for plant in ("kinematic", "rigid", "slip")
    for leader in LEADERS
    for follower in FOLLOWERS
    if plant in _claims(leader).plants and plant in _claims(follower).plants
]


@pytest.mark.parametrize("plant, leader, follower", COMBINATIONS)
def test_full_randomised_episode_stays_finite(plant, leader, follower):
    scenario = get_scenario("random").replace(plant=plant)
    run = rollout(
        scenario,
        baselines.make(leader, scenario=scenario),
        baselines.make(follower),
        batch_size=4,
        seed=11,
        record_every=25,
    )
    assert run.time[-1] == pytest.approx(scenario.episode_length)
    for name in ("position", "procrustes", "actions", "distance", "bearing"):
        assert np.isfinite(getattr(run, name)).all(), name
    assert not run.diverged.any()


def test_every_plant_has_a_full_set_of_baselines():
    assert {c[0] for c in COMBINATIONS} == {"kinematic", "rigid", "slip"}
    assert len(COMBINATIONS) >= 20


def test_available_lists_every_baseline_with_role_actions_plants_and_model():
    listing = baselines.available()
    assert set(listing) == set(LEADERS) | set(FOLLOWERS)
    for line in listing.values():
        assert "role:" in line and "actions:" in line and "plants:" in line and "model:" in line
    assert "slip" in listing["lpsi_slip"].split("model:")[1]
