"""ITVSMC fails alone: a follower whose design the bounds do not allow runs the documented
fallback design (flagged, with a warning) and every other formation keeps its own design."""

import dataclasses

import numpy as np
import pytest

import baselines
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


def test_one_too_fast_leader_does_not_stop_the_others_first_command_tightening():
    """The first-command cap is applied per follower: formations whose leader's first command
    fits are tightened as they would be alone; the others keep their design, flagged."""
    from baselines.sliding_mode import initial_cap, leader_drift
    from formation_env.observe import formation_view
    from formation_env.sim import BatchSim

    base = get_scenario("held_out")
    fast = dataclasses.replace(base.randomization, leader_speed_range=(1.0, 3.4))
    scenario = base.replace(randomization=fast)
    sim = BatchSim(scenario, 16, seed=20_000)
    leader = baselines.make(scenario.leader_policy, scenario=scenario)
    policy = ITVSMC()
    view = formation_view(sim)
    leader.reset(view)
    with pytest.warns(UserWarning):
        policy.reset(view)
    before = policy.parameters()["C1"].copy()
    start = {k: v.copy() for k, v in policy._initial.items()}
    fitted = tightened = 0
    with pytest.warns(UserWarning, match="first command alone exceeds"):
        for _ in range(2):
            view = formation_view(sim)
            actions = np.concatenate([leader.act(view), policy.act(view)], axis=1)
            sim.step(actions)
    after = policy.parameters()["C1"]
    v_lead, w_lead = view.forward_speed[:, view.parents[1:]], view.turn_rate[:, view.parents[1:]]
    for b in range(16):
        drift = leader_drift(v_lead[b], w_lead[b], start["bearing"][b], start["distance"][b],
                             view.offset)  # fmt: skip
        try:
            cap = initial_cap(start["error"][b], start["distance"][b], start["gamma"][b], drift,
                              switch_ratio=3.0, bounds=(0.9 * 3.0, 0.9 * 4.0),
                              follower_offset=view.offset)  # fmt: skip
        except ValueError:
            continue  # this formation alone does not fit: kept as designed
        fitted += 1
        np.testing.assert_array_equal(after[b], np.minimum(before[b], cap))
        tightened += int((after[b] < before[b]).any())
    assert 0 < fitted < 16 and tightened >= 1
