"""ITVSMC on starts table 1 does not list: for every start the design accepts, the command
before the clip stays within the bounds and |s| ≤ Φ on every step, including the step where
the leader's first command (it starts at rest) reaches the followers."""

import numpy as np
import pytest

import baselines
from baselines.rollout import rollout
from baselines.sliding_mode import ITVSMC
from formation_env import presets
from formation_env.scenario import FollowerStart

BOUNDS = np.array([3.0, 4.0])  # |v| ≤ 3 m/s, |ω| ≤ 4 rad/s


def _grid_run(policy, starts, seconds=20.0):
    """One formation whose followers (all of the leader, desired (3, 0.5)) start at ``starts``
    (they do not interact: each is an independent run); the worst pre-clip command / bound and
    |s|/Φ of each over the run."""
    n = len(starts)
    scenario = presets.get("paper_a_case1").replace(
        follower_start=tuple(FollowerStart(l=l0, psi=p0, heading=0.0, speed=0.0)
                             for l0, p0 in starts),
        parents=(0,) * n, desired_distance=(3.0,) * n, desired_bearing=(0.5,) * n,
        episode_length=seconds,
    )  # fmt: skip
    worst = {"command": np.zeros(n), "surface": np.zeros(n)}

    def record(view, sim):
        internals = policy.last_internals
        command = (np.abs(internals["command"][0]) / BOUNDS).max(axis=-1)
        surface = (np.abs(internals["surface"][0]) / policy._params["Phi"][0]).max(axis=-1)
        worst["command"] = np.maximum(worst["command"], command)
        worst["surface"] = np.maximum(worst["surface"], surface)

    leader = baselines.make(scenario.leader_policy, scenario=scenario)
    rollout(scenario, leader, policy, record_every=10**9, hook=record)
    return worst


GRID = [(float(l0), float(p0)) for l0 in np.arange(1.0, 5.01, 0.5)
        for p0 in np.round(np.arange(-1.0, 1.301, 0.1), 3)]  # fmt: skip


@pytest.mark.parametrize("initial_leader", ["first_command", "bounds"])
def test_every_accepted_start_keeps_commands_and_surface_in_bounds(initial_leader):
    worst = _grid_run(ITVSMC(initial_leader=initial_leader), GRID)  # every start is accepted
    outside = np.flatnonzero((worst["command"] > 1.0) | (worst["surface"] > 1.0))
    bad = [(GRID[i], worst["command"][i], worst["surface"][i]) for i in outside]
    assert not bad


def test_the_rest_broadcast_alone_breaks_the_bound_for_a_valid_start():
    """The design from the leader's broadcast at reset only (at rest: (0, 0)) — what the
    default replaced: the start (4.0, 0.1) leaves the bounds and the boundary layer."""
    worst = _grid_run(ITVSMC(initial_leader="broadcast"), [(4.0, 0.1)])
    assert worst["command"][0] > 1.1 and worst["surface"][0] > 1.0
    fixed = ITVSMC()
    worst = _grid_run(fixed, [(4.0, 0.1)])
    assert worst["command"][0] <= 0.91  # the margin, 0.9 × the bound, at the first command
    assert fixed.parameters()["C1"][0, 0] == pytest.approx(0.2201, abs=1e-4)


def test_first_command_mode_leaves_table_1_designs_unchanged():
    for name in ("paper_a_case1", "paper_a_case2"):
        scenario = presets.get(name)
        chosen = []
        for mode in ("first_command", "broadcast"):
            policy = ITVSMC(initial_leader=mode)
            leader = baselines.make(scenario.leader_policy, scenario=scenario)
            rollout(scenario, leader, policy, steps=3, record_every=10**9)
            chosen.append(policy.parameters())
        for key in chosen[0]:
            np.testing.assert_array_equal(chosen[0][key], chosen[1][key], err_msg=key)


def test_initial_leader_is_checked():
    with pytest.raises(ValueError, match="itvsmc.initial_leader"):
        ITVSMC(initial_leader="frobnicate")


def test_batch_shape_change_and_an_infeasible_first_command_do_not_crash():
    from formation_env.observe import formation_view
    from formation_env.sim import BatchSim

    scenario = presets.get("paper_a_case1")
    policy = ITVSMC()
    two = formation_view(BatchSim(scenario, 2))
    policy.reset(two)
    policy.act(two)
    assert policy.act(formation_view(BatchSim(scenario, 3))).shape == (3, 3, 2)
    leader = baselines.make(scenario.leader_policy, scenario=scenario)
    tight = ITVSMC(budget="initial", speed_bound=0.3)  # the first command alone is too much
    with pytest.warns(UserWarning, match="first command alone exceeds"):
        rollout(scenario, leader, tight, steps=3, record_every=10**9)
