"""The compiled sliding-mode law (itvsmc, smc) against the same law written with numpy arrays
(the reference implementation, the policy's former act), step by step along a run."""

import math

import numpy as np
import pytest

import baselines
from baselines.sliding_mode import leader_drift
from formation_env import BatchSim, get_scenario
from formation_env.observe import formation_view


def _numpy_step(policy, view, integral):
    """One step of the law in numpy; returns (internals, the new integral)."""
    p = policy._params
    error = np.empty((*view.distance.shape, 2))
    error[..., 0] = view.distance - view.desired_distance
    error[..., 1] = math.pi - np.mod(math.pi - (view.bearing - view.desired_bearing), 2 * math.pi)
    elapsed = view.time - policy._start
    tau = elapsed[:, None, None]
    shifting = tau < p["t_f"]
    surface = error + p["C"] * integral + np.where(shifting, p["A"] * tau + p["B"], 0.0)
    parents = view.parents[1:]
    drift = leader_drift(view.forward_speed[:, parents], view.turn_rate[:, parents],
                         view.bearing, view.distance, view.offset)  # fmt: skip
    w = (-drift - p["C"] * error - np.where(shifting, p["A"], 0.0)
         - p["K"] * np.clip(surface / p["Phi"], -1.0, 1.0))  # fmt: skip
    l, gamma = view.distance, view.relative_heading
    command = np.empty_like(w)
    command[..., 0] = np.cos(gamma) * w[..., 0] - l * np.sin(gamma) * w[..., 1]
    command[..., 1] = (np.sin(gamma) * w[..., 0] + l * np.cos(gamma) * w[..., 1]) / view.offset
    clipped = np.clip(command, -policy._bounds, policy._bounds)
    internals = {"error": error, "surface": surface, "command": command, "clipped": clipped}
    return internals, integral + error * view.control_dt


@pytest.mark.parametrize(
    "name, law, steps",
    [("paper_a_case1", "itvsmc", 400), ("paper_a_case2", "smc", 300),
     ("paper_b_mu07", "itvsmc", 300)],
)  # fmt: skip
def test_the_compiled_law_equals_the_numpy_law(name, law, steps):
    scenario = get_scenario(name)
    sim = BatchSim(scenario, batch_size=4, seed=0)
    leader = baselines.make(scenario.leader_policy, scenario=scenario)
    followers = baselines.make(law)
    view = formation_view(sim)
    leader.reset(view)
    followers.reset(view)
    rng = np.random.default_rng(0)
    clipped_steps = 0
    for _ in range(steps):
        view = formation_view(sim)
        integral = followers._integral.copy()
        expected, integral_after = _numpy_step(followers, view, integral)
        command = followers.act(view)
        for key, value in expected.items():
            np.testing.assert_allclose(followers.last_internals[key], value, rtol=1e-12,
                                       atol=1e-12, err_msg=key)  # fmt: skip
        np.testing.assert_allclose(followers._integral, integral_after, rtol=1e-12, atol=1e-15)
        clipped_steps += int((expected["command"] != expected["clipped"]).any())
        actions = np.concatenate([leader.act(view), command + rng.normal(0, 0.3, command.shape)],
                                 axis=1)  # fmt: skip
        sim.step(actions)
    assert clipped_steps < steps  # mostly unsaturated: the law's own terms were compared
