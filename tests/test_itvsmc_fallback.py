"""ITVSMC fails alone: a follower whose design the bounds do not allow runs the documented
fallback design (flagged, with a warning) and every other formation keeps its own design."""

import dataclasses

import numpy as np
import pytest

from baselines.sliding_mode import ITVSMC, design_itvsmc
from formation_env import get_scenario
from train.evaluate import run_episodes

KWARGS = dict(speed_bound=3.0, turn_rate_bound=4.0, follower_offset=0.3, leader_offset=0.3,
              control_dt=1e-3)  # fmt: skip


def test_an_infeasible_entry_changes_no_other_entrys_design():
    # a follower 15 m from a 3 m slot: the designed transient would cross its leader
    e0 = np.array([[12.0, 0.1], [0.5, 0.1], [-1.0, 0.3]])
    l0, gamma, drift = np.array([15.0, 3.5, 2.0]), np.array([0.2, 0.3, 0.1]), np.zeros((3, 2))
    with pytest.raises(ValueError, match="switch_ratio"):
        design_itvsmc(ITVSMC(on_infeasible="raise").design, e0, l0, gamma, 3.0, drift, **KWARGS)
    design = ITVSMC().design
    together = design_itvsmc(design, e0, l0, gamma, 3.0, drift, **KWARGS)
    assert together["feasible"].tolist() == [False, True, True]
    for j in (1, 2):
        alone = design_itvsmc(design, e0[j], l0[j], gamma[j], 3.0, drift[j], **KWARGS)
        for key in ("A", "B", "C", "K", "Phi", "t_f"):
            np.testing.assert_array_equal(together[key][j], alone[key], err_msg=key)
    for key in ("A", "C", "K", "Phi", "t_f"):
        assert np.all(np.isfinite(together[key][0])) and np.all(together["C"][0] > 0), key
    assert together["l_min"][0] > 0


def test_fast_leaders_no_longer_stop_an_evaluation():
    """Leaders above ~2.7 m/s leave ITVSMC's steady-state budget no room: those formations
    fall back, the evaluation runs to the end with finite metrics."""
    base = get_scenario("held_out")
    fast = base.replace(randomization=dataclasses.replace(base.randomization,
                                                          leader_speed_range=(2.8, 3.2)),
                        episode_length=4.0)  # fmt: skip
    with pytest.raises(ValueError, match="itvsmc.(budget|disturbance_bound|margin)"):
        run_episodes(ITVSMC(on_infeasible="raise"), fast, episodes=6, seed=20_000)
    policy = ITVSMC()
    with pytest.warns(UserWarning, match="infeasible"):
        metrics = run_episodes(policy, fast, episodes=6, seed=20_000)
    assert np.isfinite(metrics["procrustes_mean"]).all()
    assert not policy.design_details["feasible"].all()


def test_on_infeasible_is_checked():
    with pytest.raises(ValueError, match="itvsmc.on_infeasible"):
        ITVSMC(on_infeasible="ignore")
