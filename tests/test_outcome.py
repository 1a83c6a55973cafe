"""The compiled step outcome (formation_env/outcome.py, reward._terms) against the numpy
geometry (itself tested against a brute-force Procrustes search) and the reward formula."""

import numpy as np
import pytest

from formation_env import reward
from formation_env.geometry import desired_formation, procrustes_distance, wrap_angle
from formation_env.geometry_compiled import procrustes
from formation_env.measure import HEADING, LOOK_AHEAD, MOTION_CHANNELS, POSITION
from formation_env.outcome import (
    COLLISION,
    DIVERGED,
    EPISODE_LIMITS,
    FORMATION_BROKEN,
    outputs,
    step_outcome,
)
from formation_env.sim import SimArrays


@pytest.mark.parametrize("parents", [(-1, 0, 0), (-1, 0, 1, 2), (-1, 2, 0, 1, 1)])
def test_procrustes_equals_the_numpy_geometry(parents):
    rng = np.random.default_rng(len(parents))
    robots = len(parents)
    parents = np.array(parents, dtype=np.int64)
    point = rng.normal(0, 2, (64, robots, 2))
    heading = rng.uniform(-4, 4, (64, robots))
    l_d = rng.uniform(0.5, 2, robots - 1)
    psi_d = rng.uniform(-3, 3, robots - 1)
    desired = desired_formation(point[:, 0], heading, parents, l_d, psi_d)
    expected = procrustes_distance(point, desired)
    assert expected.min() > 0.1
    np.testing.assert_allclose(procrustes(point, heading, parents, l_d, psi_d), expected, 1e-12)
    # at the desired formation d_P vanishes (to rounding)
    exact = procrustes(desired, heading, parents, l_d, psi_d)
    assert exact.max() < 1e-12


def _outcome(point, position, broken=np.inf, radius=0.4, diverged=None):
    rng = np.random.default_rng(0)
    batch = point.shape[0]
    heading = rng.uniform(-3, 3, (batch, 3))
    distance, bearing = rng.uniform(0, 3, (batch, 2)), rng.uniform(-3, 3, (batch, 2))
    parents = np.array([-1, 0, 0], dtype=np.int64)
    l_d, psi_d = np.array([1.0, 1.5]), np.array([2.5, -2.5])
    diverged = np.zeros(batch, bool) if diverged is None else diverged
    steps = np.full(batch, 30)
    actions = rng.uniform(-1, 1, (batch, 1, 2))
    learners = np.array([1], dtype=np.int64)
    motion = np.zeros((batch, 3, MOTION_CHANNELS))
    motion[..., LOOK_AHEAD : LOOK_AHEAD + 2] = point
    motion[..., POSITION : POSITION + 2] = position
    motion[..., HEADING] = heading
    errors = np.stack([distance, bearing, np.zeros_like(bearing)], axis=-1)
    zeros = np.zeros((batch, 3, 2))
    sim = SimArrays(2, zeros, zeros, zeros, zeros[..., 0], zeros, parents, l_d, psi_d, diverged,
                    steps)  # fmt: skip
    limits = np.array([(radius, broken, 7.0, 100)], dtype=EPISODE_LIMITS)
    out = outputs(batch, 1, 0)
    step_outcome(
        sim, motion, errors, learners, actions, limits,
        reward.reward_record(reward.RewardWeights()), out,
    )  # fmt: skip
    return (heading, distance, bearing, actions), out[1:]


def test_errors_collisions_terminations_and_rewards():
    rng = np.random.default_rng(0)
    point = rng.normal(0, 1, (200, 3, 2))
    position = point - 0.3
    (heading, distance, bearing, actions), result = _outcome(point, position)
    d_p, e_l, e_psi, code, terms, rewards = result
    np.testing.assert_allclose(e_l, distance[:, 1:] - 1.5)
    np.testing.assert_allclose(e_psi, wrap_angle(bearing[:, 1:] + 2.5))
    gaps = np.linalg.norm(position[:, :, None] - position[:, None], axis=-1)
    gaps[:, range(3), range(3)] = np.inf
    hit = (gaps < 0.8).any(axis=(1, 2))
    assert 0 < hit.sum() < 200
    np.testing.assert_array_equal(code, np.where(hit, COLLISION, 0))
    expected_terms, expected = reward.compute(
        reward.RewardWeights(), d_p, e_l, e_psi, actions, np.where(hit, 70, 0), 7.0
    )
    np.testing.assert_allclose(rewards, expected)
    np.testing.assert_allclose(terms[..., 4], expected_terms["termination"])
    assert _outcome(point, position, radius=-1.0)[1][3].max() == 0  # collisions off
    broken = _outcome(point, position, broken=np.median(d_p), radius=-1.0)[1][3]
    np.testing.assert_array_equal(broken, np.where(d_p > np.median(d_p), FORMATION_BROKEN, 0))
    diverged = np.arange(200) % 2 == 0
    first = _outcome(point, position, broken=0.0, diverged=diverged)[1][3]
    np.testing.assert_array_equal(first, np.where(diverged, DIVERGED, np.where(hit, COLLISION, 3)))


def test_reward_terms_follow_the_formula():
    rng = np.random.default_rng(1)
    weights = reward.RewardWeights(procrustes=1.5, distance=0.3, bearing=0.7, effort=0.2)
    d_p, e_l, e_psi = rng.uniform(0, 2, 4), rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    u = rng.uniform(-1, 1, (4, 3, 2))
    left = np.array([0, 5, 0, 2])
    terms, rewards = reward.compute(weights, d_p, e_l, e_psi, u, left, 4.0)
    assert list(terms) == list(reward.REWARD_TERMS)
    np.testing.assert_allclose(terms["procrustes"], -1.5 * np.repeat(d_p[:, None], 3, 1))
    np.testing.assert_allclose(terms["distance"], -0.3 * np.abs(e_l))
    np.testing.assert_allclose(terms["bearing"], -0.7 * np.abs(e_psi))
    np.testing.assert_allclose(terms["effort"], -0.2 * (u**2).sum(-1))
    np.testing.assert_allclose(terms["termination"], -1.5 * 4.0 * np.repeat(left[:, None], 3, 1))
    np.testing.assert_allclose(rewards, sum(terms.values()))
    _, team = reward.compute(weights, d_p, e_l, e_psi, u, left, 4.0, team=True)
    np.testing.assert_allclose(team, np.repeat(rewards.mean(1)[:, None], 3, 1))
