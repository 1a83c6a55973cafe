"""Neighbour observations: against a plain computation, compiled equal to numpy through the
env, padding when a formation has fewer robots than k."""

import math

import numpy as np
import pytest

from formation_env import parallel_env
from formation_env.neighbours import PAD_DISTANCE, neighbours, neighbours_numpy
from formation_env.observe import formation_view
from formation_env.presets import get
from formation_env.sim import BatchSim


def _moved_view(seed=4, steps=30):
    scenario = get("random").replace(parents=(0, 0, 1), desired_distance=(4.0, 4.0, 3.0),
                                     desired_bearing=(2.4, -2.4, 3.1),
                                     follower_start=({"x": -3.0, "y": 3.0}, {"x": -3.0, "y": -3.0},
                                                     {"x": -6.0, "y": 3.5}))  # fmt: skip
    sim = BatchSim(scenario, batch_size=3, seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        sim.step(rng.uniform(-3, 3, (3, 4, 2)))
    return formation_view(sim)


def _plain(view, k):
    """One follower, one neighbour at a time: distances sorted in Python, a rotation by −φ."""
    batch, robots = view.position.shape[:2]
    out = np.zeros((batch, robots - 1, 4 * k))
    for b in range(batch):
        for f in range(robots - 1):
            me = f + 1
            here, v_me, phi = view.position[b, me], view.velocity[b, me], view.heading[b, me]
            others = sorted((math.dist(view.position[b, r], here), r)
                            for r in range(robots) if r != me)  # fmt: skip
            for i in range(k):
                if i >= len(others):
                    out[b, f, 4 * i : 4 * i + 4] = (PAD_DISTANCE, 0, 0, 0)
                    continue
                r = others[i][1]
                d, v = view.position[b, r] - here, view.velocity[b, r] - v_me
                rot = np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]])
                out[b, f, 4 * i : 4 * i + 4] = (*(rot @ d), *(rot @ v))
    return out


@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_neighbours_match_a_plain_computation(k):
    view = _moved_view()
    np.testing.assert_allclose(neighbours_numpy(view, k), _plain(view, k), atol=1e-12)


def test_compiled_neighbours_equal_the_numpy_ones_in_the_env():
    envs = [parallel_env("random", extra_observations=(neighbours(2, compiled=c),))
            for c in (True, False)]  # fmt: skip
    observations = [env.reset(seed=7)[0] for env in envs]
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = {a: rng.uniform(-1, 1, 2) for a in envs[0].agents}
        observations = [env.step(actions)[0] for env in envs]
        for agent in observations[0]:
            np.testing.assert_allclose(observations[0][agent], observations[1][agent], rtol=1e-6)
    size = envs[0].observation_space("follower_0").shape[0]
    assert size == parallel_env("random").observation_space("follower_0").shape[0] + 8


def test_missing_neighbours_are_padded_far_ahead_and_k_is_checked():
    view = _moved_view()
    out = neighbours_numpy(view, 5)  # 4 robots: each follower has 3 others
    np.testing.assert_array_equal(
        out[..., 12:16], np.broadcast_to([PAD_DISTANCE, 0, 0, 0], out[..., 12:16].shape)
    )
    for bad in (0, 65, 2.0, True):
        with pytest.raises(ValueError, match="neighbours: k"):
            neighbours(bad)
