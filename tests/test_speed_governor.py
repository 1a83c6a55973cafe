"""leader_speed_governor (docs/beyond.md, section 4) on paper B's B3: μ = 0.3, slip-unaware
leader and followers at 2.5 m/s, where the ungoverned leader spins out at the L corner and the
formation breaks; governed, it holds its V."""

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
        runs[name] = rollout(scenario, leader, baselines.make("lpsi_io"), hook=hook)
    return runs, np.array(factors)


def test_the_governor_keeps_b3s_formation(b3):
    runs, _ = b3
    plain = runs["leader_io"].procrustes[:, 0]
    governed = runs["leader_speed_governor"].procrustes[:, 0]
    assert governed.max() < 4.0 and 10.0 < plain.max()  # 10 m: the broken distance
    assert governed[-1] < 0.5 < 10.0 < plain[-1]  # the V is back by 25 s; ungoverned, lost
    assert runs["leader_speed_governor"].look_ahead[-1, 0, 0, 1] > 15.0  # up the second leg


def test_it_slows_before_the_corner(b3):
    runs, factors = b3
    leader_x = runs["leader_speed_governor"].look_ahead[1:, 0, 0, 0]
    before = leader_x < 10.0  # the L corner is at x = 10 m
    assert factors[before].min() < 0.9  # already braking on the approach
    assert factors.min() < 0.3  # sized for the formation's outer follower through the corner
    assert factors[-1] > 0.95  # and back to the full speed after it


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match="friction_use"):
        baselines.make("leader_speed_governor", scenario=get_scenario("paper_b_mu03"),
                       friction_use=-1.0)  # fmt: skip


def test_the_evaluator_measures_the_leaders_progress_along_its_path():
    from train.evaluate import run_episodes

    scenario = get_scenario("paper_b_mu07").replace(episode_length=3.0)  # before the corner
    metrics = run_episodes(baselines.make("lpsi_io"), scenario, 2, 0)
    np.testing.assert_allclose(metrics["nominal_progress"], 7.5)
    np.testing.assert_allclose(metrics["leader_progress"], 7.5, atol=0.1)


@pytest.mark.slow
def test_the_beyond_table_has_every_law_behind_both_leaders():
    from baselines.reproduction import beyond

    rows = beyond.run(episodes=4)
    assert len(rows) == 2 * len(beyond.LEADERS) * len(beyond.POLICIES)
    for row in rows:
        lost = row["all"]["time_lost"]["mean"]
        assert (lost > 0.5) if row["leader"] == "governor" else (abs(lost) < 0.5), row
    assert "| exact | governor | lpsi_io |" in beyond.table(rows)
