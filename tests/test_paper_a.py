"""Paper A (docs/sliding_mode.md): Kanayama leader, ITVSMC and SMC followers, A1–A3.

A1 runs in the default suite (one 90 s rollout, ~30 s); A2 and A3 run under ``-m slow`` from one
:func:`run_paper_a` (all three experiments in one rollout, ~40 s).
"""

import json
import math

import numpy as np
import pytest

import baselines
from baselines.base import Policy
from baselines.kanayama import Kanayama
from baselines.reproduction import paper_a
from baselines.rollout import rollout
from baselines.sliding_mode import ITVSMC, SMC, design_itvsmc
from formation_env import presets
from formation_env.observe import formation_view
from formation_env.params import SimParams
from formation_env.sim import BatchSim

SPEED_BOUND, TURN_BOUND = 3.0, 4.0


class ConstantLeader(Policy):
    """A leader holding one unicycle command."""

    name = "constant"
    role = "leader"
    action_type = "unicycle"

    def __init__(self, command=(0.0, 0.0)):
        self.command = np.asarray(command, dtype=float)

    def act(self, view):
        return np.broadcast_to(self.command, (view.batch_size, 1, 2)).copy()


class IdleFollowers(Policy):
    name = "idle"
    role = "followers"
    action_type = "unicycle"

    def act(self, view):
        return np.zeros((view.batch_size, view.num_followers, 2))


def _view(name="paper_a_case1", batch_size=1):
    sim = BatchSim(presets.get(name), batch_size=batch_size, action_types="unicycle")
    return sim, formation_view(sim)


# --- the reproduction experiments (docs/reproduction.md) ---------------------------------------


def _assert_itvsmc_verdict(run):
    verdict = run["verdict"]
    assert run["controller"] == "itvsmc"
    assert verdict["steps"] == 90_000  # evaluated on every control step of the 90 s run
    assert verdict["max_abs_s0"] <= 1e-12
    assert verdict["max_s_over_phi"] <= 1.0
    assert verdict["max_v_cmd_over_bound"] <= 1.0
    assert verdict["max_omega_cmd_over_bound"] <= 1.0
    assert verdict["tail_steps"] == 5000
    assert verdict["max_mean_abs_e_85_90"] <= 1e-5
    # The stored series agree with the verdict (subsampled, so only as bounds).
    s1, s2 = np.abs(run["s1"]), np.abs(run["s2"])
    phi1, phi2 = np.asarray(run["parameters"]["Phi1"]), np.asarray(run["parameters"]["Phi2"])
    assert np.all(s1 <= phi1[:, None]) and np.all(s2 <= phi2[:, None])
    assert np.max(np.abs(run["v_cmd"])) <= SPEED_BOUND
    assert np.max(np.abs(run["omega_cmd"])) <= TURN_BOUND


def test_a1_itvsmc_meets_the_spec_assertions():
    run = paper_a.run_a1()
    _assert_itvsmc_verdict(run)
    assert run["scenario"] == "paper_a_case1" and run["followers"] == [1, 2, 3]
    # Paper A's table-1 A-row is e(0): our B = −e(0) and A t_f = e(0).
    params = run["parameters"]
    np.testing.assert_allclose(params["B1"], [-2.0, -0.1, 1.5], atol=1e-12)
    np.testing.assert_allclose(params["B2"], [-0.4, -0.01, -0.2], atol=1e-12)
    np.testing.assert_allclose(
        np.multiply(params["A1"], params["t_f1"]), [2.0, 0.1, -1.5], atol=1e-12
    )
    json.dumps(run)  # plain python


@pytest.fixture(scope="module")
def paper_a_results():
    return paper_a.run_paper_a()


@pytest.mark.slow
def test_paper_a_a1_a2_spec_assertions(paper_a_results):
    _assert_itvsmc_verdict(paper_a_results["A1"])
    _assert_itvsmc_verdict(paper_a_results["A2"])
    assert paper_a_results["A2"]["scenario"] == "paper_a_case2"
    np.testing.assert_allclose(
        paper_a_results["A2"]["parameters"]["B1"], [1.5, 2.5, 3.5], atol=1e-12
    )


@pytest.mark.slow
def test_paper_a_a3_smc_vs_itvsmc(paper_a_results):
    a3 = paper_a_results["A3"]
    assert set(paper_a.A3_VARIANTS) <= set(a3)
    for variant in ("itvsmc", "itvsmc_disturbed"):
        verdict = a3[variant]["verdict"]
        assert verdict["max_abs_s0"] <= 1e-12, variant
        assert verdict["max_s_over_phi"] <= 1.0, variant
        # designed for the disturbance bound: K1 ≥ 0.1 √(1 + L_F²)
        assert min(a3[variant]["parameters"]["K1"]) >= 0.1 * math.hypot(1.0, 0.3)
    for variant in ("smc", "smc_disturbed"):
        run = a3[variant]
        # s(0) = e(0): the first stored row is t = 0.
        assert run["t"][0] == 0.0
        np.testing.assert_allclose(np.asarray(run["s1"])[:, 0], np.asarray(run["e1"])[:, 0])
        np.testing.assert_allclose(np.asarray(run["s2"])[:, 0], np.asarray(run["e2"])[:, 0])
        assert run["verdict"]["max_abs_s0"] == pytest.approx(2.0)  # follower 1: l0 − l_d
        # a reaching phase longer than 1 s (the far follower; and the formation)
        phase = run["metrics"]["reaching_phase"]
        assert phase[0] is not None and phase[0] > 1.0, variant
        assert max(p for p in phase if p is not None) > 1.0
    # The undisturbed comparison runs are the same experiment as A1 for SMC's s(0) ≠ 0.
    assert a3["smc"]["verdict"]["max_s_over_phi"] > 1.0
    rows = a3["table"]
    assert len(rows) == 4 * 3 and {r["variant"] for r in rows} == set(paper_a.A3_VARIANTS)
    json.dumps(paper_a_results)


@pytest.mark.slow
def test_plot_paper_a_writes_pngs(paper_a_results, tmp_path):
    paths = paper_a.plot_paper_a(paper_a_results, tmp_path)
    assert len(paths) == 12
    for path in paths:
        with open(path, "rb") as handle:
            assert handle.read(8) == b"\x89PNG\r\n\x1a\n"


def test_run_paper_a_matches_the_separate_runs_and_plots(tmp_path):
    """The one-rollout fast path reproduces run_a1 / run_a2 / run_a3 exactly (short runs)."""
    steps = 1500
    merged = paper_a.run_paper_a(steps=steps, record_every=50)
    a1 = paper_a.run_a1(steps=steps, record_every=50)
    a2 = paper_a.run_a2(steps=steps, record_every=50)
    a3 = paper_a.run_a3(steps=steps, record_every=50)
    for key in ("e1", "e2", "s1", "s2", "v_cmd", "omega_cmd", "x", "y"):
        np.testing.assert_allclose(merged["A1"][key], a1[key], rtol=0, atol=1e-12)
        np.testing.assert_allclose(merged["A2"][key], a2[key], rtol=0, atol=1e-12)
        for variant in paper_a.A3_VARIANTS:
            np.testing.assert_allclose(merged["A3"][variant][key], a3[variant][key], atol=1e-12)
    assert merged["A1"]["verdict"]["max_mean_abs_e_85_90"] is None  # never reached 85 s
    assert merged["A3"]["smc_disturbed"]["disturbed"]
    # The disturbance really acts: the applied commands differ from the policy's by d(t).
    run = merged["A3"]["itvsmc_disturbed"]
    t = np.asarray(run["t"])
    expected = np.asarray(run["v"]) + 0.1 * np.sin(2.0 * t)
    np.testing.assert_allclose(run["v_applied"], expected, atol=1e-12)
    paths = paper_a.plot_paper_a(merged, tmp_path)
    assert {p.rsplit("/", 1)[1] for p in paths} >= {"A1_errors.png", "A3_inputs.png"}


# --- Kanayama ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("pose", "saturates"), [((3.2, 3.0, 0.3), False), ((3.2, 2.0, 0.0), True)])
def test_kanayama_law_against_a_hand_computation(pose, saturates):
    scenario = presets.get("paper_a_case1")
    sim = BatchSim(scenario, batch_size=1, action_types="unicycle")
    sim.state[0, 0] = pose  # leader (x, y, θ)
    sim.time = np.array([1.0])
    view = formation_view(sim)
    leader = Kanayama(scenario=scenario, max_speed=10.0, max_turn_rate=10.0)
    leader.reset(view)
    v, w = leader.act(view)[0, 0]
    # reference at t = 1: x = 3.5, y = sin(1.75) + 1.75 + 1, f' = 0.5 cos(1.75) + 0.5
    x, y, theta = pose
    x_r = 3.5
    y_r = math.sin(1.75) + 2.75
    slope = 0.5 * math.cos(1.75) + 0.5
    theta_r = math.atan(slope)
    v_r = 0.5 * math.sqrt(1 + slope**2)
    w_r = 0.5 * (-0.25 * math.sin(1.75)) / (1 + slope**2)
    dx, dy = x_r - x, y_r - y
    e_x = math.cos(theta) * dx + math.sin(theta) * dy
    e_y = -math.sin(theta) * dx + math.cos(theta) * dy
    e_t = theta_r - theta
    assert v == pytest.approx(v_r * math.cos(e_t) + 1.0 * e_x, abs=1e-12)
    assert w == pytest.approx(w_r + v_r * (0.3 * e_y + 1.0 * math.sin(e_t)), abs=1e-12)
    # the default clips: 0 ≤ v ≤ 0.8, |ω| ≤ 0.15
    clipped = Kanayama(scenario=scenario).act(view)[0, 0]
    assert clipped[0] == pytest.approx(min(max(v, 0.0), 0.8), abs=1e-15)
    assert clipped[1] == pytest.approx(min(max(w, -0.15), 0.15), abs=1e-15)
    assert (abs(w) > 0.15) == saturates


def test_kanayama_converges_on_a_straight_reference():
    scenario = presets.get("paper_a_case1").replace(
        path={"name": "straight", "heading": 0.3, "reference_speed": 0.5},
        leader_start=(-1.0, 1.0, -0.4),
        sim=SimParams(physics_dt=0.01, control_dt=0.01),
        episode_length=80.0,
    )
    leader = Kanayama(path=scenario.path)
    trajectory = rollout(scenario, leader, IdleFollowers(), record_every=100)
    path = scenario.make_path()
    error = leader.last_error[0]
    assert np.all(np.abs(error) < 1e-3), error
    final = path.reference(trajectory.time[-1])
    end = trajectory.position[-1, 0, 0]
    assert math.hypot(end[0] - final.x, end[1] - final.y) < 1e-3
    # it started far off (1.4 m from the reference point): convergence, not standing still
    start = path.reference(0.0)
    assert math.hypot(-1.0 - start.x, 1.0 - start.y) > 1.0


def test_kanayama_needs_a_path_and_checks_its_fields():
    _, view = _view()
    with pytest.raises(ValueError, match="path"):
        Kanayama().reset(view)
    for field, value in (("k_x", -1.0), ("k_y", float("nan")), ("max_turn_rate", 0.0)):
        with pytest.raises(ValueError, match=field):
            Kanayama(path="straight", **{field: value})
    with pytest.raises(ValueError, match="max_speed"):
        Kanayama(path="straight", min_speed=0.5, max_speed=0.2)
    assert isinstance(baselines.make("kanayama", path="sinusoid"), Kanayama)


# --- ITVSMC design and the law ----------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper_a_case1", "paper_a_case2"])
@pytest.mark.parametrize("disturbance", [0.0, 0.1])
def test_itvsmc_parameters_satisfy_their_constraints(name, disturbance):
    _, view = _view(name)
    policy = ITVSMC(disturbance_bound=disturbance)
    policy.reset(view)
    params = policy.parameters()
    e0 = np.stack(
        (view.distance - view.desired_distance, view.bearing - view.desired_bearing), axis=-1
    )
    for channel in (1, 2):
        e = e0[..., channel - 1]
        np.testing.assert_allclose(params[f"A{channel}"] * params[f"t_f{channel}"], e, atol=1e-14)
        np.testing.assert_allclose(params[f"B{channel}"], -e, atol=0)
        np.testing.assert_allclose(params[f"Phi{channel}"], 0.2 * params[f"K{channel}"])
        assert np.all(params[f"C{channel}"] > 0) and np.all(params[f"t_f{channel}"] > 0)
    # K dominates the disturbance seen in each channel's s-dynamics
    d1 = disturbance * math.hypot(1.0, view.offset)
    assert np.all(params["K1"] > d1)
    assert np.all(params["K2"] > d1 / policy.design_details["l_min"])
    # C is the tightest of its caps, and the t = 0 command lies inside 0.9 × the bounds
    caps = np.minimum(policy.design_details["C_budget"], policy.design_details["C_initial"])
    np.testing.assert_allclose(params["C1"], np.minimum(caps, 2.0))
    command = policy.act(view)
    assert np.all(np.abs(policy.last_internals["surface"]) <= 1e-15)
    raw = policy.last_internals["command"]
    assert np.all(np.abs(raw[..., 0]) <= 0.9 * SPEED_BOUND + 1e-12)
    assert np.all(np.abs(raw[..., 1]) <= 0.9 * TURN_BOUND + 1e-12)
    np.testing.assert_array_equal(command, raw)
    # at least one follower uses its t = 0 budget or its steady-state budget to the full
    assert np.any(params["C1"] < 2.0)


def test_itvsmc_initial_cap_is_tight_when_it_binds():
    _, view = _view("paper_a_case1")
    policy = ITVSMC(budget="initial", max_surface_gain=100.0)
    policy.reset(view)
    policy.act(view)
    raw = policy.last_internals["command"][0]
    ratio = np.maximum(
        np.abs(raw[:, 0]) / (0.9 * SPEED_BOUND), np.abs(raw[:, 1]) / (0.9 * TURN_BOUND)
    )
    np.testing.assert_allclose(ratio, 1.0, rtol=1e-9)  # every follower exactly on its cap


def test_itvsmc_worst_case_budget_is_infeasible_with_the_default_offset():
    _, view = _view()
    with pytest.raises(ValueError, match="budget"):
        ITVSMC(budget="worst_case", on_infeasible="raise").reset(view)
    fallback = ITVSMC(budget="worst_case")
    with pytest.warns(UserWarning, match="infeasible"):
        fallback.reset(view)
    assert not fallback.design_details["feasible"].any()  # every follower runs the fallback


def test_design_function_is_vectorised():
    e0 = np.array([[2.0, 0.4], [0.1, 0.01], [-1.5, 0.2]])
    kwargs = dict(
        speed_bound=3.0,
        turn_rate_bound=4.0,
        follower_offset=0.3,
        leader_offset=0.3,
        control_dt=1e-3,
    )
    design = ITVSMC().design
    l0, gamma, drift = np.array([5.0, 3.1, 1.5]), np.array([0.9, 0.51, 0.7]), np.zeros((3, 2))
    together = design_itvsmc(design, e0, l0, gamma, 3.0, drift, **kwargs)
    for j in range(3):
        alone = design_itvsmc(design, e0[j], l0[j], gamma[j], 3.0, drift[j], **kwargs)
        for key in ("A", "C", "K", "t_f"):
            np.testing.assert_allclose(together[key][j], alone[key], rtol=1e-15)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: ITVSMC(margin=1.5), "margin"),
        (lambda: ITVSMC(margin=0.0), "margin"),
        (lambda: ITVSMC(budget="optimistic"), "budget"),
        (lambda: ITVSMC(switch_ratio=0.0), "switch_ratio"),
        (lambda: ITVSMC(disturbance_bound=-0.1), "disturbance_bound"),
        (lambda: ITVSMC(disturbance_bound=(0.1, 0.1, 0.1)), "disturbance_bound"),
        (lambda: ITVSMC(reaching_gain=(0.05, 0.0)), "reaching_gain"),
        (lambda: ITVSMC(boundary_ratio=float("inf")), "boundary_ratio"),
        (lambda: ITVSMC(leader_speed_bound=-1), "leader_speed_bound"),
        (lambda: ITVSMC(speed_bound=0.0), "speed_bound"),
        (lambda: ITVSMC(max_surface_gain="fast"), "max_surface_gain"),
        (lambda: ITVSMC(surface_gain=1.0), "surface_gain"),
        (lambda: SMC(surface_gain=0.0), "surface_gain"),
        (lambda: SMC(switching_gain=(0.2, -0.1)), "switching_gain"),
        (lambda: SMC(boundary_ratio=0.0), "boundary_ratio"),
    ],
)
def test_bad_parameters_raise_naming_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_disturbance_bound_too_large_for_the_budget_raises():
    _, view = _view()
    with pytest.raises(ValueError, match="disturbance_bound"):
        ITVSMC(disturbance_bound=2.0, on_infeasible="raise").reset(view)


def _one_step(policy, leader_command=(0.5, 0.1)):
    """Warm the leader's broadcast with one step, reset ``policy`` there, close one step."""
    # a 0.1 ms step: the forward difference's O(Δt·ë) error is then ~1e-4
    sim_params = SimParams(physics_dt=1e-4, control_dt=1e-4)
    scenario = presets.get("paper_a_case1").replace(sim=sim_params)
    sim = BatchSim(scenario, batch_size=1, action_types="unicycle")
    actions = np.zeros((1, scenario.num_robots, 2))
    actions[0, 0] = leader_command
    sim.step(actions)  # now the broadcast (v_L, ω_L) equals what the leader does next
    before = formation_view(sim)
    policy.reset(before)
    actions[:, 1:] = policy.act(before)
    internals = policy.last_internals
    sim.step(actions)
    after = formation_view(sim)
    rate = (ITVSMC.errors(after) - ITVSMC.errors(before)) / scenario.sim.control_dt
    return rate, internals, policy.parameters()


def test_one_closed_loop_step_gives_the_sliding_dynamics_itvsmc():
    rate, internals, p = _one_step(ITVSMC())
    e = internals["error"][0]
    assert np.all(np.abs(internals["surface"]) < 1e-15)  # on the surface: sat(s/Φ) = 0
    for c in (0, 1):
        i = str(c + 1)
        expected = -p["C" + i][0] * e[:, c] - p["A" + i][0]
        np.testing.assert_allclose(rate[0, :, c], expected, rtol=0, atol=3e-4)
        # the shifting term matters: leaving out A would fail for the far followers
        assert np.max(np.abs(rate[0, :, c] + p["C" + i][0] * e[:, c])) > 0.01


def test_one_closed_loop_step_gives_the_sliding_dynamics_smc():
    rate, internals, p = _one_step(SMC())
    e, s = internals["error"][0], internals["surface"][0]
    np.testing.assert_array_equal(s, e)  # s(0) = e(0)
    for c in (0, 1):
        i = str(c + 1)
        sat = np.clip(s[:, c] / p["Phi" + i][0], -1, 1)
        expected = -p["C" + i][0] * e[:, c] - p["K" + i][0] * sat
        np.testing.assert_allclose(rate[0, :, c], expected, rtol=0, atol=3e-4)


def test_sliding_mode_is_batched_and_resets_by_mask():
    sim, view = _view(batch_size=3)
    batched = ITVSMC()
    batched.reset(view)
    single = ITVSMC()
    single_sim, single_view = _view(batch_size=1)
    single.reset(single_view)
    np.testing.assert_array_equal(batched.act(view)[1], single.act(single_view)[0])
    for name, value in batched.parameters().items():
        assert value.shape == (3, 3), name
    # a masked reset restarts only the chosen formations' integrals and clocks
    actions = np.zeros((3, 4, 2))
    actions[:, 0] = (0.5, 0.1)
    for _ in range(5):
        actions[:, 1:] = batched.act(view)
        sim.step(actions)
        view = formation_view(sim)
    integral = batched._integral.copy()
    batched.reset(view, mask=np.array([False, True, False]))
    np.testing.assert_array_equal(batched._integral[[0, 2]], integral[[0, 2]])
    assert np.all(batched._integral[1] == 0.0)
    batched.act(view)
    assert batched.last_internals["time"][1] == 0.0 and batched.last_internals["time"][0] > 0.0
    assert np.all(np.abs(batched.last_internals["surface"][1]) <= 1e-15)


def test_sliding_mode_clips_to_the_bounds():
    _, view = _view()
    policy = SMC(surface_gain=5.0, switching_gain=2.0)
    command = policy.act(view)
    raw = policy.last_internals["command"]
    assert np.any(np.abs(raw[..., 1]) > TURN_BOUND)  # a hand-set gain this large saturates
    assert np.all(np.abs(command[..., 0]) <= SPEED_BOUND)
    assert np.all(np.abs(command[..., 1]) <= TURN_BOUND)
    np.testing.assert_array_equal(command, np.clip(raw, [-3, -4], [3, 4]))


@pytest.mark.parametrize("plant", ["rigid", "slip"])
def test_policies_drive_the_dynamic_plants(plant):
    scenario = presets.get("paper_a_case1").replace(plant=plant)
    trajectory = rollout(scenario, Kanayama(scenario=scenario), ITVSMC(), steps=200)
    assert not trajectory.diverged.any()
    assert np.all(np.isfinite(trajectory.distance))
    assert np.abs(trajectory.actions[-1, 0, 0, 0]) > 0.1  # the leader drives


def test_registry_builds_the_sliding_mode_policies():
    assert isinstance(baselines.make("itvsmc", disturbance_bound=0.1), ITVSMC)
    assert isinstance(baselines.make("smc"), SMC)
    text = baselines.available()
    assert "followers" in text["itvsmc"] and "leader" in text["kanayama"]
