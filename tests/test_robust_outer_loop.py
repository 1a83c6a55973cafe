"""The robust outer loop (lpsi_slip_robust) against lpsi_slip when the laws are told a robot
20 % heavier than it is, on seeded held-out episodes (docs/beyond.md)."""

import baselines
from formation_env import get_scenario
from formation_env.controller_model import ControllerModel
from train.evaluate import run_episodes


def test_the_outer_loop_reduces_the_distortion_under_a_mass_mismatch():
    told = ControllerModel(mass_scale=1.2, inertia_scale=1.2)
    scenario = get_scenario("held_out").replace(controller_model=told)
    score = {
        name: run_episodes(baselines.make(name), scenario, 16, 20000)["procrustes_mean"].mean()
        for name in ("lpsi_slip", "lpsi_slip_robust")
    }
    assert score["lpsi_slip_robust"] < 0.8 * score["lpsi_slip"], score
