"""The compiled lpsi_kinematic and lpsi_io laws (baselines/lpsi_compiled.py) against the same
laws written with numpy arrays (the reference implementation: the project's numpy geometry,
relative-motion and model functions, 2x2 solves)."""

import numpy as np
import pytest

import baselines
from baselines import models, relative
from formation_env import BatchSim, get_scenario
from formation_env.geometry import lpsi_drift, lpsi_input_matrix_inverse, wrap_angle
from formation_env.observe import formation_view


def _errors(view):
    return np.stack([view.distance - view.desired_distance,
                     wrap_angle(view.bearing - view.desired_bearing)], axis=-1)  # fmt: skip


def _parents(view, array):
    return array[:, view.parents[1:]]


def _numpy_kinematic(view, gains):
    nu = -np.asarray(gains) * _errors(view)
    drift = lpsi_drift(view.distance, view.bearing, _parents(view, view.forward_speed),
                       _parents(view, view.turn_rate), view.offset)  # fmt: skip
    inverse = lpsi_input_matrix_inverse(view.distance, view.relative_heading, view.offset)
    return np.einsum("...ij,...j->...i", inverse, nu - drift)


def _numpy_io(view, stiffness, damping, min_distance):
    rho = view.look_ahead[:, 1:] - _parents(view, view.look_ahead)
    rho_dot = view.look_ahead_velocity[:, 1:] - _parents(view, view.look_ahead_velocity)
    rel = relative.relative(rho, rho_dot, min_distance)
    model = models.rigid_acceleration(view.heading[:, 1:], view.forward_speed[:, 1:],
                                      view.turn_rate[:, 1:], view.robot)  # fmt: skip
    rate = np.stack([rel.distance_rate, rel.bearing_rate - _parents(view, view.turn_rate)], -1)
    nu = -damping * rate - stiffness * _errors(view)
    free = relative.second_remainder(rel, rho_dot)
    free[..., 1] -= _parents(view, view.turn_acceleration)
    leader_acc = _parents(view, view.look_ahead_acceleration)
    free += np.einsum("...ij,...j->...i", rel.jacobian, model.drift - leader_acc)
    torque = np.linalg.solve(rel.jacobian @ model.gain, (nu - free)[..., None])[..., 0]
    bound = view.robot.torque_max
    return np.clip(np.nan_to_num(torque, nan=0.0), -bound, bound)


def _numpy_slip(view, previous, gains=(50.0, 200.5, 102.0), damping=0.05, min_distance=0.2,
                robust=None, alpha=1.0):  # fmt: skip
    """The slip-sensitive law in numpy; ``previous`` (acc, turn_acc) of all robots, or None.
    ``robust``: the integral sliding-mode outer loop's state dict (K, phi, integral, offset),
    written out independently of the compiled one. ``alpha``: the broadcast low-pass's gain
    (1: the raw broadcast)."""
    kp, kv, ki = gains
    if previous is None:
        previous = (view.look_ahead_acceleration.copy(), view.turn_acceleration.copy())
    rho = view.look_ahead[:, 1:] - _parents(view, view.look_ahead)
    rho_dot = view.look_ahead_velocity[:, 1:] - _parents(view, view.look_ahead_velocity)
    rel = relative.relative(rho, rho_dot, min_distance)
    terms = models.slip_jerk(view.heading[:, 1:], view.velocity[:, 1:], view.turn_rate[:, 1:],
                             view.wheel_speeds[:, 1:], view.mu[:, 1:], view.robot,
                             view.traction)  # fmt: skip
    acc, turn = view.look_ahead_acceleration, view.turn_acceleration  # the broadcast
    if alpha != 1.0:  # low-passed, then differenced
        acc = previous[0] + alpha * (acc - previous[0])
        turn = previous[1] + alpha * (turn - previous[1])
    jerk = (acc - previous[0]) / view.control_dt
    turn_jerk = (turn - previous[1]) / view.control_dt
    rho_ddot = terms.acceleration - _parents(view, acc)
    z_dot = np.stack([rel.distance_rate, rel.bearing_rate - _parents(view, view.turn_rate)], -1)
    z_ddot = relative.second(rel, rho_dot, rho_ddot)
    z_ddot[..., 1] -= _parents(view, turn)
    e = _errors(view)
    nu = -ki * z_ddot - kv * z_dot - kp * e
    if robust is not None:  # σ from the measured accelerations
        seen = view.look_ahead_acceleration[:, 1:] - _parents(view, acc)
        seen_ddot = relative.second(rel, rho_dot, seen)
        seen_ddot[..., 1] -= _parents(view, turn)
        raw = seen_ddot + ki * z_dot + kv * e + kp * robust["integral"]
        if robust["offset"] is None:
            robust["offset"] = raw.copy()
        nu -= robust["K"] * np.clip((raw - robust["offset"]) / robust["phi"], -1.0, 1.0)
        robust["integral"] = robust["integral"] + e * view.control_dt
    free = relative.third_remainder(rel, rho_dot, rho_ddot)
    free[..., 1] -= _parents(view, turn_jerk)
    free += np.einsum("...ij,...j->...i", rel.jacobian, terms.jerk.drift - _parents(view, jerk))
    torque = models.damped_torques(rel.jacobian @ terms.wheel_geometry, terms.torque_gain,
                                   terms.torque_gain_at_zero_slip, nu - free, damping)  # fmt: skip
    bound = view.robot.torque_max
    current = (np.array(acc), np.array(turn))
    torque = np.nan_to_num(torque, nan=0.0)
    if robust is not None:  # anti-windup: σ restarts from zero where a torque saturated
        saturated = (np.abs(torque) > bound).any(axis=-1)
        restart = raw + kp * e * view.control_dt
        robust["offset"] = np.where(saturated[..., None], restart, robust["offset"])
    return np.clip(torque, -bound, bound), current


def _views(name, plant_changes, steps=120, seed=2):
    """Views along a perturbed run: off-slot starts, random leader torques, a tree formation."""
    scenario = get_scenario(name).replace(**plant_changes)
    sim = BatchSim(scenario, batch_size=12, seed=seed)
    rng = np.random.default_rng(seed)
    sim.state[..., :2] += rng.normal(0, 1.0, (12, sim.num_robots, 2))
    sim.state[..., 2] += rng.normal(0, 0.8, (12, sim.num_robots))
    law = baselines.make("lpsi_io" if scenario.plant != "kinematic" else "lpsi_kinematic")
    for _ in range(steps):
        view = formation_view(sim)
        yield view
        actions = np.zeros((12, sim.num_robots, 2))
        actions[:, 0] = rng.normal(0, 3.0 if scenario.plant != "kinematic" else 0.5, (12, 2))
        actions[:, 1:] = law.act(view)
        sim.step(actions)


TREE = {
    "parents": (0, 0, 1),
    "desired_distance": (4.0, 4.0, 3.0),
    "desired_bearing": (2.4, -2.4, 3.0),
    "follower_start": ({"x": -3.0, "y": 3.0}, {"x": -3.0, "y": -3.0}, {"x": -6.0, "y": 4.0}),
}


@pytest.mark.parametrize("name", ["paper_b_mu07", "paper_b_no_slip", "paper_b_mu03"])
def test_lpsi_io_equals_the_numpy_law(name):
    law = baselines.make("lpsi_io", stiffness=0.7, damping=1.5)
    saturated = []
    for view in _views(name, TREE):
        torque = law.act(view)
        np.testing.assert_allclose(torque, _numpy_io(view, 0.7, 1.5, 0.2), rtol=1e-12,
                                   atol=1e-12)  # fmt: skip
        saturated.append(np.abs(torque) >= view.robot.torque_max)
    assert 0.001 < np.mean(saturated) < 0.9  # both regimes were exercised


@pytest.mark.parametrize("name, changes", [("paper_a_case2", {}), ("paper_b_mu07", TREE)])
def test_lpsi_kinematic_equals_the_numpy_law(name, changes):
    law = baselines.make("lpsi_kinematic", distance_gain=1.3, bearing_gain=0.8)
    for view in _views(name, {**changes}, steps=60):
        np.testing.assert_allclose(law.act(view), _numpy_kinematic(view, (1.3, 0.8)),
                                   rtol=1e-12, atol=1e-12)  # fmt: skip


def test_lpsi_slip_with_its_broadcast_filter_equals_the_numpy_law():
    law = baselines.make("lpsi_slip", jerk_filter=0.1)
    previous = None
    for view in _views("paper_b_mu03", TREE, steps=150):
        torque = law.act(view)
        alpha = view.control_dt / (0.1 + view.control_dt)
        expected, previous = _numpy_slip(view, previous, alpha=alpha)
        np.testing.assert_allclose(torque, expected, rtol=1e-12, atol=1e-12)
    raw, _ = _numpy_slip(view, previous)
    assert not np.allclose(raw, expected)  # the filter changed the law


@pytest.mark.parametrize("name", ["paper_b_mu03", "paper_b_mu07"])
def test_lpsi_slip_equals_the_numpy_law(name):
    law = baselines.make("lpsi_slip")
    previous, saturated = None, []
    for view in _views(name, TREE, steps=150):
        torque = law.act(view)
        expected, previous = _numpy_slip(view, previous)
        np.testing.assert_allclose(torque, expected, rtol=1e-12, atol=1e-12)
        saturated.append(np.abs(torque) >= view.robot.torque_max)
    assert 0.001 < np.mean(saturated) < 0.95  # both regimes were exercised


@pytest.mark.parametrize("name", ["paper_b_mu03", "paper_b_mu07"])
def test_lpsi_slip_robust_equals_the_numpy_outer_loop(name):
    """The integral sliding-mode outer loop (docs/sliding_mode.md) against its numpy form."""
    K, phi = np.array([6.0, 9.0]), np.array([0.7, 1.3])
    law = baselines.make("lpsi_slip_robust", switching_gain=tuple(K), boundary_layer=tuple(phi))
    plain = baselines.make("lpsi_slip")
    previous, robust, saturated, changed = None, {"K": K, "phi": phi, "offset": None}, [], []
    for view in _views(name, TREE, steps=150):
        if previous is None:
            robust["integral"] = np.zeros((view.batch_size, view.num_followers, 2))
        torque = law.act(view)
        expected, previous = _numpy_slip(view, previous, robust=robust)
        np.testing.assert_allclose(torque, expected, rtol=1e-10, atol=1e-10)
        saturated.append(np.abs(torque) >= view.robot.torque_max)
        changed.append(np.abs(torque - plain.act(view)).max())
    assert 0.001 < np.mean(saturated) < 0.95  # both regimes, and so the anti-windup, exercised
    assert max(changed) > 0.1  # the outer loop did act
