"""The compiled measurement (formation_env/measure.py) against an independent numpy computation
of the same quantities: the array functions of dynamics.quantities, the plants' numpy
right-hand sides with each robot's own parameters, geometry.formation_l_psi_gamma, and the
observation formulas written with numpy."""

import dataclasses

import numpy as np
import pytest

from formation_env import BatchSim, get_scenario
from formation_env.dynamics import rigid, slip
from formation_env.dynamics.quantities import look_ahead_motion, slip_angle, slip_ratios
from formation_env.geometry import formation_l_psi_gamma, wrap_angle
from formation_env.observe import follower_observations, formation_view, observation_fields
from formation_env.params import HALF_AXLE, INERTIA, MASS, WHEEL_INERTIA, WHEEL_RADIUS

CASES = [  # (scenario, plant, action types)
    ("paper_a_case1", "kinematic", "unicycle"),
    ("paper_b_no_slip", "rigid", "torque"),
    ("paper_b_mu07", "slip", "torque"),
    ("random", "slip", "unicycle"),  # randomised masses, μ, paths
]


def _sim(name, plant, action_type, seed=3, steps=40):
    scenario = get_scenario(name)
    if scenario.plant != plant:
        scenario = scenario.replace(plant=plant)
    sim = BatchSim(scenario, batch_size=5, seed=seed, action_types=action_type)
    rng = np.random.default_rng(seed)
    scale = 0.5 * sim.action_bounds
    for _ in range(steps):
        sim.step(scale * rng.uniform(-1, 1, (5, sim.num_robots, 2)))
    return sim


def _numpy_derivative(sim):
    """The plant derivative with each robot's own (randomised) parameters."""
    state, held, p = sim.state, sim.applied_torque, sim.params
    mass, inertia, wheel = p[..., MASS], p[..., INERTIA], p[..., WHEEL_INERTIA]
    robot, traction = sim.scenario.robot, sim.scenario.traction
    if sim.plant == "rigid":
        out = rigid.rigid_rhs(
            state[..., 2], state[..., 3], state[..., 4], held[..., 0], held[..., 1],
            mass, inertia, wheel, robot.wheel_radius, robot.half_axle, robot.com_offset,
        )  # fmt: skip
    else:
        out = slip.slip_rhs(
            *(state[..., k] for k in range(2, 8)), held[..., 0], held[..., 1],
            mass, inertia, wheel, robot.wheel_radius, robot.half_axle, robot.com_offset,
            traction.stiffness, traction.shape, traction.curvature, traction.velocity_epsilon,
            sim.mu,
        )  # fmt: skip
    return np.stack(np.broadcast_arrays(*out), axis=-1)


@pytest.mark.parametrize("name, plant, action_type", CASES)
def test_view_equals_the_numpy_quantities(name, plant, action_type):
    sim = _sim(name, plant, action_type)
    view = formation_view(sim)
    command = sim.last_action if plant == "kinematic" else None
    motion = sim.kinematics()
    derivative = np.zeros(sim.state.shape) if plant == "kinematic" else _numpy_derivative(sim)
    point, velocity, acceleration = look_ahead_motion(
        sim.state, derivative, plant, sim.scenario.robot, command
    )
    distance, bearing, gamma = formation_l_psi_gamma(point, sim.state[..., 2], sim.parents)
    expected = {
        "position": motion.position, "heading": motion.heading, "velocity": motion.velocity,
        "turn_rate": motion.turn_rate, "forward_speed": motion.forward_speed,
        "look_ahead": point, "look_ahead_velocity": velocity,
        "look_ahead_acceleration": acceleration, "distance": distance, "bearing": bearing,
        "relative_heading": gamma,
    }  # fmt: skip
    if plant != "kinematic":
        p = sim.params
        wheels = sim.state[..., -2:]
        expected["wheel_speeds"] = wheels
        if plant == "rigid":
            spin = derivative[..., 3] - derivative[..., 4]
            expected["turn_acceleration"] = p[..., WHEEL_RADIUS] * spin / (2 * p[..., HALF_AXLE])
        else:
            expected["turn_acceleration"] = derivative[..., 5]
        assert np.abs(expected["look_ahead_acceleration"]).max() > 0.01  # not a trivial case
    for field, value in expected.items():
        np.testing.assert_allclose(
            getattr(view, field), value, rtol=1e-12, atol=1e-12, err_msg=field
        )


@pytest.mark.parametrize("name, plant, action_type", CASES)
def test_observations_equal_the_numpy_formulas(name, plant, action_type):
    sim = _sim(name, plant, action_type)
    view = formation_view(sim)
    obs = follower_observations(view, slip_signals=True, true_mu=True)
    assert obs.shape == (5, sim.scenario.num_followers, len(observation_fields(True, True)))
    parents = view.parents[1:]
    heading = view.heading[:, 1:]
    rho = view.look_ahead[:, 1:] - view.look_ahead[:, parents]
    rho_dot = view.look_ahead_velocity[:, 1:] - view.look_ahead_velocity[:, parents]
    l = view.distance
    cross = rho[..., 0] * rho_dot[..., 1] - rho[..., 1] * rho_dot[..., 0]
    c, s = np.cos(heading), np.sin(heading)
    lateral = -s * view.velocity[:, 1:, 0] + c * view.velocity[:, 1:, 1]
    if plant != "kinematic":
        lateral = lateral - view.robot.com_offset * view.turn_rate[:, 1:]
    acc = view.look_ahead_acceleration[:, parents]
    columns = [
        l - view.desired_distance,
        wrap_angle(view.bearing - view.desired_bearing),
        np.sum(rho * rho_dot, axis=-1) / l,
        cross / l**2 - view.turn_rate[:, parents],
        np.sin(view.relative_heading), np.cos(view.relative_heading),
        view.forward_speed[:, 1:], view.turn_rate[:, 1:], lateral,
        view.wheel_speeds[:, 1:, 0], view.wheel_speeds[:, 1:, 1],
        view.forward_speed[:, parents], view.turn_rate[:, parents],
        c * acc[..., 0] + s * acc[..., 1], -s * acc[..., 0] + c * acc[..., 1],
        view.turn_acceleration[:, parents], l, np.sin(view.bearing), np.cos(view.bearing),
    ]  # fmt: skip
    if plant == "slip":
        state = sim.state[:, 1:]
        ratios = slip_ratios(state, view.robot, view.traction)
        columns += [ratios[..., 0], ratios[..., 1], slip_angle(state, view.robot, view.traction)]
        assert np.abs(ratios).max() > 1e-4  # the slip signals are exercised
    else:
        columns += [np.zeros_like(l)] * 3
    columns.append(view.mu[:, 1:])
    np.testing.assert_allclose(obs, np.stack(columns, axis=-1), rtol=1e-11, atol=1e-12)


def test_views_are_snapshots():
    """A view taken before a step keeps its values (the faces keep the previous view)."""
    sim = _sim("paper_b_mu07", "slip", "torque", steps=2)
    view = formation_view(sim)
    before = {k: np.copy(getattr(view, k)) for k in ("position", "look_ahead", "mu", "time")}
    sim.step(np.full((5, 3, 2), 1.0))
    for key, value in before.items():
        np.testing.assert_array_equal(getattr(view, key), value)
    with pytest.raises(ValueError):
        view.parents[0] = 3  # shared, read-only
    with pytest.raises(ValueError):
        view.look_ahead[0, 0, 0] = 3.0  # the measured fields are read-only too


@pytest.mark.parametrize("name, plant, action_type", CASES)
def test_the_envs_one_call_observations_equal_the_view_route(name, plant, action_type):
    """The env's fused call (float32, finite, learners only) gives bit-identical observations
    to follower_observations → select learners → finite_observations."""
    from formation_env.episode import OBSERVATION_LIMIT, finite_observations
    from formation_env.measure import learner_observations, observation_options

    sim = _sim(name, plant, action_type)
    view = formation_view(sim)
    robot = sim.scenario.robot
    learners = np.arange(sim.scenario.num_followers)[::-1][:2].copy()
    motion = view.motion.copy()  # the view's buffers are read-only
    motion[0, learners[0] + 1, 0] = np.nan  # exercise NaN → 0 and the clipping
    motion[1, learners[0] + 1, 8] = 1e9
    view = dataclasses.replace(view, motion=motion)
    fused = np.empty((5, 2, len(observation_fields(True, True))), dtype=np.float32)
    options = observation_options(robot, sim.scenario.traction, True, True, OBSERVATION_LIMIT)
    learner_observations(sim.arrays, view.motion, view.errors, options, learners, fused)
    route = finite_observations(follower_observations(view, True, True)[:, learners])
    assert fused.dtype == np.float32 and np.abs(fused).max() == OBSERVATION_LIMIT
    np.testing.assert_array_equal(fused, route)
