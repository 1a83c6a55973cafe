"""The compiled leader_io law (baselines/leader.py) against the same law written with numpy
arrays, 2x2 solves and the paths' numpy queries (the reference implementation)."""

import numpy as np
import pytest
from numpy_laws import numpy_kanayama, numpy_leader_slip

import baselines
from baselines import models
from baselines.relative import dot
from formation_env import BatchSim, get_scenario
from formation_env.observe import formation_view
from formation_env.presets import OUT_OF_FAMILY_PATHS
from formation_env.scenario import Randomization


def _numpy_leader_io(policy, view, segment):
    path = policy.path.paths[0]
    segment = path.advance(view.look_ahead[:, 0], segment)
    q = path.query(view.look_ahead[:, 0], segment)
    velocity = view.look_ahead_velocity[:, 0]
    tangent, normal = models.unit(q.heading), models.normal(q.heading)
    along, h1_dot = dot(tangent, velocity), dot(normal, velocity)
    shrink = 1.0 - q.curvature * q.lateral
    heading = view.heading[:, 0]
    v0, w = view.forward_speed[:, 0], view.turn_rate[:, 0]
    robot = view.robot
    offset = robot.look_ahead + robot.com_offset
    u, n = models.unit(heading), models.normal(heading)
    centripetal = (v0 * w)[:, None] * n - (offset * w**2)[:, None] * u
    wanted_h1 = -policy.damping * h1_dot - policy.stiffness * q.lateral
    wanted_h2 = -policy.speed_gain * (v0 - view.leader_speed)
    rhs1 = wanted_h1 - dot(normal, centripetal) + q.curvature * along**2 / shrink
    rows = np.zeros((view.batch_size, 2, 2))
    rows[:, 0, 0] = dot(normal, u)
    rows[:, 0, 1] = offset * np.maximum(dot(normal, n), policy.min_alignment)
    rows[:, 1, 0] = 1.0
    body = np.linalg.solve(rows, np.stack([rhs1, wanted_h2], axis=-1)[..., None])[..., 0]
    model = models.rigid_body_acceleration(v0, w, robot)
    torque = np.linalg.solve(model.gain, (body - model.drift)[..., None])[..., 0]
    return np.clip(torque, -robot.torque_max, robot.torque_max), segment


SPLINE = {"path": get_scenario("random").randomization.paths[3], "randomization": None}


@pytest.mark.parametrize(
    "name, changes", [("paper_b_mu07", {}), ("paper_b_no_slip", {}), ("paper_b_mu03", SPLINE)]
)
def test_leader_io_equals_the_numpy_law(name, changes):
    scenario = get_scenario(name).replace(**changes)
    sim = BatchSim(scenario, batch_size=16, seed=1)
    rng = np.random.default_rng(1)
    sim.state[..., :2] += rng.normal(0, 1.0, (16, sim.num_robots, 2))  # off the path
    sim.state[..., 2] += rng.normal(0, 1.5, (16, sim.num_robots))
    leader = baselines.make("leader_io", scenario=scenario)
    view = formation_view(sim)
    leader.reset(view)
    saturated = []
    for _ in range(150):
        view = formation_view(sim)
        expected, segment = _numpy_leader_io(leader, view, leader.segment.copy())
        torque = leader.act(view)[:, 0]
        np.testing.assert_array_equal(leader.segment, segment)
        np.testing.assert_allclose(torque, expected, rtol=1e-10, atol=1e-10)
        saturated.append(np.abs(torque) >= scenario.robot.torque_max)
        full = np.zeros((16, sim.num_robots, 2))
        full[:, 0] = torque
        sim.step(full)
    assert 0.01 < np.mean(saturated) < 0.9  # both regimes were exercised


def test_partial_reset_requeries_only_the_reset_formations():
    scenario = get_scenario("random")
    sim = BatchSim(scenario, batch_size=12, seed=4)
    leader = baselines.make("leader_io", scenario=scenario)
    leader.reset(formation_view(sim))
    leader.segment[:] = 7  # stands for "advanced along the path"
    mask = np.arange(12) % 3 == 0
    sim.reset(mask=mask)
    view = formation_view(sim)
    leader.reset(view, mask)
    fresh = leader.path.query(view.look_ahead[:, 0], index=view.path_index).segment
    np.testing.assert_array_equal(leader.segment[mask], fresh[mask])
    assert (leader.segment[~mask] == 7).all()


def _perturbed_leader_run(name, changes, law, steps, seed):
    """Views along a closed-loop run of the leader ``law`` from perturbed starts: off the
    path, turned, and half of the leaders just before the L corner (the segment switch)."""
    scenario = get_scenario(name).replace(**changes)
    sim = BatchSim(scenario, batch_size=16, seed=seed, action_types=None)
    rng = np.random.default_rng(seed)
    sim.state[..., :2] += rng.normal(0, 1.0, (16, sim.num_robots, 2))
    sim.state[..., 2] += rng.normal(0, 0.8, (16, sim.num_robots))
    sim.state[::2, 0, 0] += rng.uniform(9.0, 10.5, 8)  # near x = 10, where L switches
    leader = baselines.make(law, scenario=scenario)
    leader.reset(formation_view(sim))
    for _ in range(steps):
        view = formation_view(sim)
        yield leader, view
        full = np.zeros((16, sim.num_robots, 2))
        full[:, :1] = leader.act(view)
        sim.step(full)


@pytest.mark.parametrize("name", ["paper_b_mu03", "paper_b_mu07"])
def test_leader_slip_equals_the_numpy_law(name):
    saturated, switched = [], np.zeros(16, dtype=bool)
    start = None
    for leader, view in _perturbed_leader_run(name, {}, "leader_slip", 200, seed=3):
        if start is None:
            start = leader.segment.copy()
        expected, segment = numpy_leader_slip(leader, view, leader.segment.copy())
        torque = leader.act(view)[:, 0]
        np.testing.assert_array_equal(leader.segment, segment)
        np.testing.assert_allclose(torque, expected, rtol=1e-12, atol=1e-12)
        saturated.append(np.abs(torque) >= view.robot.torque_max)
        switched |= leader.segment != start
    assert 0.01 < np.mean(saturated) < 0.9  # both regimes were exercised
    assert 0 < switched.sum() < 16  # some leaders took the next segment during the run


def test_leader_slip_checks_its_gains():
    for field, value in (("gains", (1.0, 2.0)), ("speed_gains", (1.0, float("nan")))):
        with pytest.raises(ValueError, match=field):
            baselines.make("leader_slip", path="l_shape", **{field: value})


SINUSOIDS = tuple(p for p in OUT_OF_FAMILY_PATHS if p["name"] == "sinusoid")
KANAYAMA_RUNS = [
    ("paper_a_case1", {}),  # the sinusoid reference, compiled
    ("paper_a_case2", {"randomization": Randomization(paths=SINUSOIDS)}),  # per formation
    ("out_of_family", {"plant": "kinematic", "leader_policy": "kanayama"}),  # a mixed family
    ("paper_b_mu07", {"path": {"name": "sinusoid", "x0": 0.0, "speed_x": 1.0}}),  # Pc − d u
    ("paper_a_case2", {"path": {"name": "circle", "radius": 6.0}}),  # numpy reference
]


@pytest.mark.parametrize("name, changes", KANAYAMA_RUNS)
def test_kanayama_equals_the_numpy_law(name, changes):
    clipped = []
    for leader, view in _perturbed_leader_run(name, changes, "kanayama", 150, seed=5):
        expected, error, unclipped = numpy_kanayama(leader, view)
        command = leader.act(view)
        np.testing.assert_allclose(command, expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(leader.last_error, error, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(leader.last_command, unclipped, rtol=1e-12, atol=1e-12)
        clipped.append(command[:, 0] != unclipped)
    assert 0.01 < np.mean(clipped) < 0.99  # both regimes were exercised
