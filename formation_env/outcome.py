"""What a control step's outcome needs, compiled: the formation's Procrustes distance d_P, the
followers' (e_l, e_ψ), robot-disc collisions, the termination code and the reward terms
(:func:`step_outcome`), and the env's one call after the physics that also measures the view
and builds the observations (:func:`observe_and_score`).

Same definitions as the numpy functions of :mod:`formation_env.geometry` (desired_formation with
the actual headings, procrustes_distance: docs/geometry.md), written per formation in scalar code
(tests/test_outcome.py compares them).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from formation_env.geometry_compiled import procrustes, wrap
from formation_env.measure import (
    BEARING,
    DISTANCE,
    HEADING,
    LOOK_AHEAD,
    POSITION,
    learner_observations,
    measure,
)
from formation_env.reward import BROKEN_DISTANCE_WHEN_OFF, REWARD_TERMS, terms_kernel

NO_TERMINATION, DIVERGED, COLLISION, FORMATION_BROKEN = 0, 1, 2, 3
"""Termination codes of :func:`step_outcome`; where several apply the first wins."""
TERMINATION_NAMES = ("none", "diverged", "collision", "formation_broken")
"""The name of each termination code (``info["termination"]`` is the code, an int)."""


EPISODE_LIMITS = np.dtype(
    [
        ("collision_radius", "f8"),  # m; < 0: collisions off
        ("broken_distance", "f8"),  # d_P above this breaks the formation, m (inf: never)
        ("penalty_distance", "f8"),  # D of the termination penalty, m
        ("max_steps", "i8"),  # the time limit, control steps
    ]
)
"""The named bundle of the episode-end rules (a one-element structured array)."""


def episode_limits(scenario: Any) -> np.ndarray:
    """The read-only :data:`EPISODE_LIMITS` bundle of a scenario."""
    broken, radius = scenario.formation_broken_distance, scenario.collision_radius
    limits = np.zeros(1, dtype=EPISODE_LIMITS)
    limits[0] = (
        -1.0 if radius is None else radius,
        math.inf if broken is None else broken,
        BROKEN_DISTANCE_WHEN_OFF if broken is None else broken,
        scenario.max_steps,
    )
    limits.setflags(write=False)
    return limits


class StepOutputs(NamedTuple):
    """The arrays :func:`observe_and_score` fills (see :func:`outputs`)."""

    observations: np.ndarray  # (B, F_learn, n) float32 (n = 0: not built there)
    distortion: np.ndarray  # (B,) d_P, m
    distance_error: np.ndarray  # (B, F_learn) e_l, m
    bearing_error: np.ndarray  # (B, F_learn) e_ψ, rad
    code: np.ndarray  # (B,) int64 termination code
    terms: np.ndarray  # (B, F_learn, 5) reward terms, REWARD_TERMS order
    rewards: np.ndarray  # (B, F_learn)


@njit(cache=True)
def step_outcome(sim, motion, errors, learners, actions, limits, reward, out):
    """One control step's outcome from the buffers of :func:`formation_env.measure.measure`,
    for the followers ``learners`` (indices into the followers), into ``out`` (a
    :class:`StepOutputs`). ``sim`` is a :class:`formation_env.sim.SimArrays`, ``limits`` an
    :data:`EPISODE_LIMITS` (robot discs of ``collision_radius`` around the reference points
    collide when their gap < 2 radius; the formation is broken when d_P > ``broken_distance``)
    and ``reward`` a :data:`formation_env.reward.REWARD_RECORD`; a terminating formation's
    penalty is termination · w_p · ``penalty_distance`` · (steps left), see
    reward.RewardWeights."""
    batch, robots = motion.shape[0], motion.shape[1]
    limit, w = limits[0], reward[0]
    desired_distance, desired_bearing = sim.desired_distance, sim.desired_bearing
    point = motion[:, :, LOOK_AHEAD : LOOK_AHEAD + 2]
    distortion, code = out.distortion, out.code
    distortion[:] = procrustes(
        point, motion[:, :, HEADING], sim.parents, desired_distance, desired_bearing
    )
    code[:] = NO_TERMINATION
    penalty = np.zeros(batch)
    for b in range(batch):
        for i in range(learners.size):
            f = learners[i]
            out.distance_error[b, i] = errors[b, f, DISTANCE] - desired_distance[f]
            out.bearing_error[b, i] = wrap(errors[b, f, BEARING] - desired_bearing[f])
        collided = False
        if limit.collision_radius >= 0.0:
            for j in range(robots):
                for k in range(j + 1, robots):
                    dx = motion[b, j, POSITION] - motion[b, k, POSITION]
                    dy = motion[b, j, POSITION + 1] - motion[b, k, POSITION + 1]
                    collided = collided or math.hypot(dx, dy) < 2.0 * limit.collision_radius
        if sim.diverged[b]:
            code[b] = DIVERGED
        elif collided:
            code[b] = COLLISION
        elif distortion[b] > limit.broken_distance:
            code[b] = FORMATION_BROKEN
        if code[b] != NO_TERMINATION:
            left = max(limit.max_steps - sim.steps[b], 0)
            penalty[b] = w.termination * w.procrustes * limit.penalty_distance * left
    terms_kernel(
        reward, distortion, out.distance_error, out.bearing_error, actions, penalty, out.terms,
        out.rewards,
    )  # fmt: skip


def outputs(
    batch: int, learners: int, observation_size: int, terms: int = len(REWARD_TERMS)
) -> StepOutputs:
    """Fresh output arrays of :func:`observe_and_score` (:class:`StepOutputs`; n = 0: no
    observations built there; ``terms``: the built-in ones and room for the user's). (Filling
    arrays passed in costs less than returning new ones from numba: ~0.2 against ~0.5 µs an
    array.)"""
    size = observation_size
    return StepOutputs(
        np.empty((batch, learners if size else 0, size), dtype=np.float32),
        np.empty(batch),
        np.empty((batch, learners)),
        np.empty((batch, learners)),
        np.empty(batch, dtype=np.int64),
        np.empty((batch, learners, terms)),
        np.empty((batch, learners)),
    )


@njit(cache=True)
def observe_and_score(sim, motion, errors, options, observe, learners, actions, limits, reward,
                      out):  # fmt: skip
    """After a control step, in ONE call: :func:`formation_env.measure.measure` into the
    buffers ``motion`` and ``errors``, the learners' float32 observations
    (:func:`formation_env.measure.learner_observations` with the
    :data:`~formation_env.measure.OBSERVATION_OPTIONS` ``options``; only when ``observe``)
    and :func:`step_outcome`, into ``out`` (:func:`outputs`)."""
    measure(sim, motion, errors)
    if observe:
        learner_observations(sim, motion, errors, options, learners, out.observations)
    step_outcome(sim, motion, errors, learners, actions, limits, reward, out)
