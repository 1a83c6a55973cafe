"""BatchSim: accuracy against Radau, determinism, partial reset, divergence, inner loop, μ-map."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from formation_env import BatchSim, Friction, FrictionPatch, Scenario, SimParams, get_scenario
from formation_env.dynamics import slip

HARD_TURN = [(5.0, (0.2, 0.2)), (6.0, (6.0, -6.0)), (20.0, (0.2, 0.2))]
"""Torques held over control steps: 5 s equal from 2.5 m/s, 1 s strongly unequal, equal again."""


def _torques_at(t):
    for t_end, torque in HARD_TURN:
        if t < t_end - 1e-9:
            return torque
    return HARD_TURN[-1][1]


def _hard_turn_run(physics_dt: float):
    scenario = get_scenario("paper_b_mu03").replace(
        sim=SimParams(physics_dt=physics_dt, control_dt=0.02), episode_length=20.0
    )
    sim = BatchSim(scenario, batch_size=1)
    start = sim.state[0, 0].copy()
    actions = np.zeros((1, scenario.num_robots, 2))
    for _ in range(1000):
        actions[0, 0] = _torques_at(sim.time[0])
        sim.step(actions)
    return scenario, start, sim.state[0, 0].copy()


def test_rk4_at_the_default_step_stays_within_1mm_of_radau():
    """Issue acceptance: 20 s, μ = 0.3, a hard turn with heavy slip; RK4 at 1 ms vs Radau 1e-9."""
    scenario, start, end = _hard_turn_run(1e-3)
    y, t0 = start, 0.0
    for t_end, torque in HARD_TURN:
        sol = solve_ivp(
            lambda t, z, u=torque: slip.derivatives(
                z, np.asarray(u), scenario.robot, scenario.traction, 0.3
            ),
            (t0, t_end), y, method="Radau", rtol=1e-9, atol=1e-9,
        )  # fmt: skip
        assert sol.success
        y, t0 = sol.y[:, -1], t_end
    # The turn really slipped: the final heading is far from the rolling prediction.
    error = np.hypot(*(end[:2] - y[:2]))
    assert error < 1e-3, error
    # ... while a 10 ms step does not hold the bar: the test can tell.
    _, _, coarse = _hard_turn_run(1e-2)
    assert np.hypot(*(coarse[:2] - y[:2])) > error


def test_heavy_slip_happens_in_the_hard_turn():
    scenario = get_scenario("paper_b_mu03")
    sim = BatchSim(scenario.replace(sim=SimParams(control_dt=0.02)), batch_size=1)
    actions = np.zeros((1, 3, 2))
    worst = 0.0
    from formation_env.dynamics.quantities import slip_ratios

    for k in range(300):
        actions[0, 0] = _torques_at(k * 0.02)
        sim.step(actions)
        worst = max(
            worst, np.abs(slip_ratios(sim.state[0, 0], scenario.robot, scenario.traction)).max()
        )
    assert worst > 0.5  # far past the traction peak at ≈ 0.18


def test_same_seed_same_trajectories_bitwise_over_1000_steps():
    scenario = get_scenario("random")

    def run(seed):
        sim = BatchSim(scenario, batch_size=8, seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(1000):
            sim.step(rng.uniform(-3, 3, size=(8, 3, 2)))
            out.append(sim.state.copy())
        return np.array(out)

    a, b = run(7), run(7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], run(8)[0])


def test_parallel_and_serial_kernels_agree_bitwise():
    scenario = get_scenario("random")
    big = BatchSim(scenario, batch_size=64, seed=3)
    small = [BatchSim(scenario, batch_size=1) for _ in range(2)]
    for i, s in enumerate(small):
        s._full_state[:] = big._full_state[i]
        s.params[:] = big.params[i]
        s.base_mu[:] = big.base_mu[i]
        s.mu[:] = big.mu[i]
    rng = np.random.default_rng(0)
    for _ in range(50):
        actions = rng.uniform(-5, 5, size=(64, 3, 2))
        big.step(actions)
        for i, s in enumerate(small):
            s.step(actions[i : i + 1])
    for i, s in enumerate(small):
        assert np.array_equal(s.state[0], big.state[i])


def test_partial_reset_touches_only_the_masked_formations():
    sim = BatchSim(get_scenario("random"), batch_size=4, seed=1)
    for _ in range(10):
        sim.step(np.full((4, 3, 2), 1.0))
    before = sim.state.copy()
    sim.reset(mask=np.array([False, True, False, False]))
    assert np.array_equal(sim.state[[0, 2, 3]], before[[0, 2, 3]])
    assert not np.array_equal(sim.state[1], before[1])
    assert sim.steps.tolist() == [10, 0, 10, 10]
    assert sim.time[1] == 0.0
    sim.reset(options={"mask": np.array([False, False, False, True])})
    assert sim.steps.tolist() == [10, 0, 10, 0]
    with pytest.raises(ValueError, match="unknown option"):
        sim.reset(options={"seed": 3})


def test_absurd_states_are_flagged_frozen_and_isolated():
    """A wheel spun past the (here lowered) absurdity limit flags only its formation."""
    scenario = get_scenario("paper_b_mu03").replace(
        sim=SimParams(physics_dt=1e-3, control_dt=0.02, divergence_speed=60.0)
    )
    sim = BatchSim(scenario, batch_size=2)
    actions = np.zeros((2, 3, 2))
    actions[0] = 10.0  # full torque on ice spins formation 0's wheels up; formation 1 coasts
    for _ in range(400):
        sim.step(actions)
        if sim.diverged[0]:
            break
    assert sim.diverged.tolist() == [True, False]
    frozen = sim.state[0].copy()
    assert np.isfinite(frozen).all() and np.abs(frozen[:, 6:]).max() < 60.0
    sim.step(actions)
    assert np.array_equal(sim.state[0], frozen)
    sim.reset(mask=np.array([True, False]))
    assert not sim.diverged[0]


def test_a_non_finite_step_is_undone_and_flagged():
    from formation_env.params import MASS

    sim = BatchSim(get_scenario("paper_b_mu07"), batch_size=3)
    sim.step(np.zeros((3, 3, 2)))
    before = sim.state.copy()
    sim.params[1, 2, MASS] = np.nan  # a numerical fault in formation 1, robot 2
    sim.step(np.zeros((3, 3, 2)))
    assert sim.diverged.tolist() == [False, True, False]
    assert np.array_equal(sim.state[1], before[1])
    assert np.isfinite(sim.state).all()


def test_non_finite_actions_raise_before_any_change():
    sim = BatchSim(get_scenario("paper_b_mu07"), batch_size=2)
    before = sim.state.copy()
    actions = np.zeros((2, 3, 2))
    actions[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="formation 1, robot 2"):
        sim.step(actions)
    assert np.array_equal(sim.state, before)
    with pytest.raises(ValueError, match="shape"):
        sim.step(np.zeros((2, 3)))


def test_torques_are_clipped_to_the_bound():
    sim = BatchSim(get_scenario("paper_b_mu07"), batch_size=1)
    sim.step(np.full((1, 3, 2), 1e6))
    np.testing.assert_allclose(sim.applied_torque, sim.scenario.robot.torque_max)


@pytest.mark.parametrize("plant", ["rigid", "slip"])
def test_inner_loop_tracks_unicycle_commands(plant):
    scenario = get_scenario("paper_b_mu07").replace(plant=plant, sim=SimParams(control_dt=0.02))
    sim = BatchSim(scenario, batch_size=1, action_types="unicycle")
    command = np.array([1.5, 0.5])
    for _ in range(250):  # 5 s
        sim.step(np.broadcast_to(command, (1, 3, 2)))
    motion = sim.kinematics()
    np.testing.assert_allclose(motion.forward_speed[0], 1.5, atol=0.02)
    np.testing.assert_allclose(motion.turn_rate[0], 0.5, atol=0.02)


def test_kinematic_plant_takes_only_unicycle_commands():
    with pytest.raises(ValueError, match="kinematic"):
        BatchSim(get_scenario("paper_a_case1"), action_types="torque")


def test_kinematic_step_is_the_exact_arc():
    sim = BatchSim(get_scenario("paper_a_case1"))
    start = sim.state[0, 0].copy()
    for _ in range(1000):  # 1 s at 1 ms
        sim.step(np.broadcast_to([1.0, 0.5], (1, 4, 2)))
    x0, y0, th0 = start
    expected = [x0 + 2 * np.sin(0.5), y0 + 2 * (1 - np.cos(0.5)), 0.5]
    np.testing.assert_allclose(sim.state[0, 0], expected, atol=1e-10)


def test_friction_patch_sets_mu_under_the_robot():
    patch = FrictionPatch(shape="rectangle", center=(5.0, 0.0), size=(1.0, 3.0), mu=0.1)
    scenario = get_scenario("paper_b_mu07").replace(
        friction=Friction(mu=0.7, patches=(patch,)), sim=SimParams(control_dt=0.02)
    )
    sim = BatchSim(scenario)
    seen = []
    for _ in range(150):  # 3 s at 2.5 m/s: the leader crosses x = 4..6
        sim.step(np.zeros((1, 3, 2)))
        seen.append((sim.state[0, 0, 0], sim.mu[0, 0]))
    seen = np.array(seen)
    inside = np.abs(seen[:, 0] - 5.0) <= 1.0
    assert inside.any() and (~inside).any()
    # μ is sampled at the start of each step, i.e. at the previous step's end position.
    prev_x = np.concatenate([[0.0], seen[:-1, 0]])
    expected = np.where(np.abs(prev_x - 5.0) <= 1.0, 0.1, 0.7)
    np.testing.assert_allclose(seen[:, 1], expected)


def test_initial_l_psi_start_reproduces_the_requested_l_psi():
    sim = BatchSim(get_scenario("paper_a_case1"))
    l, psi, _ = sim.formation_errors()
    np.testing.assert_allclose(l[0], [5.0, 3.1, 1.5], atol=1e-12)
    np.testing.assert_allclose(psi[0], [0.9, 0.51, 0.7], atol=1e-12)


def test_randomization_draws_per_formation_ranges():
    scenario = get_scenario("random")
    sim = BatchSim(scenario, batch_size=256, seed=0)
    low, high = scenario.randomization.mu_range
    assert low <= sim.base_mu.min() and sim.base_mu.max() <= high
    assert np.ptp(sim.base_mu) > 0.3
    assert np.ptp(sim.params[..., 0]) > 1.0  # masses differ


def test_paper_b_preset_starts_with_the_papers_geometry():
    sim = BatchSim(get_scenario("paper_b_no_slip"))
    np.testing.assert_allclose(sim.state[0, :, :3], [[0, 0, 0], [-4, 4, 0], [-4, -4, 0]])
    assert sim.shape_distortion()[0] > 0.1
    assert isinstance(sim.scenario, Scenario)


def test_kinematic_robots_start_moving_at_their_initial_speed():
    scenario = get_scenario("paper_a_case1").replace(leader_speed=0.5)
    sim = BatchSim(scenario)
    motion = sim.kinematics()
    assert motion.forward_speed[0].tolist() == [0.5, 0.0, 0.0, 0.0]  # followers: speed=0


def test_time_is_an_exact_multiple_of_the_control_step():
    sim = BatchSim(get_scenario("paper_a_case1"))
    for _ in range(3000):
        sim.step(np.zeros((1, 4, 2)))
    assert sim.time[0] == 3000 * 1e-3
