"""leader_speed_governor (docs/beyond.md, section 4) on paper B's B3: μ = 0.3, slip-unaware
leader and followers at 2.5 m/s, where the ungoverned leader spins out at the L corner."""

import numpy as np
import pytest

import baselines
from baselines.rollout import rollout
from formation_env import get_scenario


@pytest.fixture(scope="module")
def b3():
    scenario = get_scenario("paper_b_mu03")
    runs, factors = {}, []
    for name in ("leader_io", "leader_speed_governor"):
        leader = baselines.make(name, scenario=scenario)
        hook = (
            (lambda v, s, law=leader: factors.append(law.factor[0]))
            if name != "leader_io"
            else None
        )
        runs[name] = rollout(scenario, leader, baselines.make("lpsi_io"), steps=12_000, hook=hook)
    return runs, np.array(factors)


def test_the_governor_keeps_b3_below_the_broken_distance(b3):
    runs, _ = b3
    plain = np.nanmax(runs["leader_io"].procrustes)
    governed = np.nanmax(runs["leader_speed_governor"].procrustes)
    assert governed < 10.0 < plain  # 10 m: the scenario's formation_broken_distance


def test_it_slows_before_the_corner(b3):
    runs, factors = b3
    leader_x = runs["leader_speed_governor"].look_ahead[1:, 0, 0, 0]
    before = leader_x < 10.0  # the L corner is at x = 10 m
    assert factors[before].min() < 0.9  # already braking on the approach
    assert factors.min() == pytest.approx(0.2)  # down to its floor through the corner


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match="friction_use"):
        baselines.make("leader_speed_governor", scenario=get_scenario("paper_b_mu03"),
                       friction_use=-1.0)  # fmt: skip
