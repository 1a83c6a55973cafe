"""Ice patches drawn per reset: μ under every robot against a plain computation, draws per
formation and reproducible, validated and round-tripped as scenario data, drawn in frames."""

import dataclasses
import math

import numpy as np
import pytest

from formation_env import IcePatches, Scenario, get_scenario
from formation_env.field_types import ScenarioError
from formation_env.render import Renderer
from formation_env.sim import BatchSim

ICE = IcePatches(count=(1, 3), radius=(2.0, 6.0), mu=(0.05, 0.1), region=(0.0, 15.0, -5.0, 5.0))


def _scenario():
    base = get_scenario("held_out")
    return base.replace(randomization=dataclasses.replace(base.randomization, ice_patches=ICE))


def test_mu_under_each_robot_is_its_disc_or_the_base():
    sim = BatchSim(_scenario(), batch_size=16, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        sim.step(np.clip(rng.normal(2.0, 2.0, (16, 3, 2)), -10, 10))
    points = sim.state[..., :2]
    sim._update_mu()  # μ is sampled at the start of each control step: sample it here
    for b in range(16):
        for r in range(3):
            expected = sim.base_mu[b]
            for x, y, radius, mu in sim.ice_patches[b]:
                if math.hypot(points[b, r, 0] - x, points[b, r, 1] - y) < radius:
                    expected = mu
            assert sim.mu[b, r] == pytest.approx(expected, abs=0.0), (b, r)
    assert (sim.mu < sim.base_mu[:, None]).any()  # some robot is on ice


def test_draws_are_per_formation_within_range_and_reproducible():
    a, b = BatchSim(_scenario(), 32, seed=9), BatchSim(_scenario(), 32, seed=9)
    np.testing.assert_array_equal(a.ice_patches, b.ice_patches)
    count = (a.ice_patches[..., 2] > 0).sum(axis=1)
    assert count.min() >= 1 and count.max() <= 3 and len(set(count.tolist())) > 1
    used = a.ice_patches[a.ice_patches[..., 2] > 0]
    assert (used[:, 2] >= 2.0).all() and (used[:, 2] <= 6.0).all()
    assert (used[:, 3] >= 0.05).all() and (used[:, 3] <= 0.1).all()
    assert (used[:, 0] >= 0).all() and (used[:, 0] <= 15).all()
    before = a.ice_patches.copy()
    a.reset(seed=10)
    assert not np.array_equal(before, a.ice_patches)  # redrawn at every reset


def test_ice_patches_are_scenario_data(tmp_path):
    scenario = _scenario()
    scenario.save(tmp_path / "ice.yaml")
    assert Scenario.load(tmp_path / "ice.yaml") == scenario
    with pytest.raises(ScenarioError, match=r"IcePatches\.count"):
        IcePatches(count=(3, 1))
    with pytest.raises(ScenarioError, match=r"IcePatches\.mu"):
        IcePatches(mu=(0.0, 0.1))
    assert get_scenario("out_of_family").randomization.ice_patches is not None


def test_frames_show_the_ice_of_the_formation_drawn():
    sim = BatchSim(_scenario(), batch_size=2, seed=3)
    renderer = Renderer(sim.scenario, width=200, height=200, view="fit", legend=False)
    with_ice = renderer.frame(sim, 0)
    sim.ice_patches[0, :, 2] = 0.0  # no disc: the ground of the scenario alone
    assert (with_ice != renderer.frame(sim, 0)).any()
