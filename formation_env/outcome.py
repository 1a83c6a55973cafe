"""What a control step's outcome needs, compiled: the formation's Procrustes distance d_P, the
followers' (e_l, e_ψ), robot-disc collisions, the termination code and the reward terms
(:func:`step_outcome`), and the env's one call after the physics that also measures the view
and builds the observations (:func:`observe_and_score`).

Same definitions as the numpy functions of :mod:`formation_env.geometry` (desired_formation with
the actual headings, procrustes_distance: SPEC §3.1), written per formation in scalar code
(tests/test_outcome.py compares them).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from formation_env.measure import (
    BEARING,
    DISTANCE,
    HEADING,
    LOOK_AHEAD,
    POSITION,
    learner_observations,
    measure,
    wrap,
)
from formation_env.reward import terms_kernel


@njit(cache=True)
def procrustes(point, heading, parents, desired_distance, desired_bearing):
    """(B,) size-and-shape Procrustes distance between the look-ahead points (B, R, 2) and the
    desired formation built down the tree from the leader's point with the parents' actual
    headings (geometry.desired_formation), m."""
    batch, robots = point.shape[0], point.shape[1]
    out = np.empty(batch)
    desired = np.empty((robots, 2))
    for b in range(batch):
        for j in range(robots):  # P_j = P_0 + the offsets of every follower from j up to 0
            x, y, node = point[b, 0, 0], point[b, 0, 1], j
            while node != 0:
                angle = heading[b, parents[node]] + desired_bearing[node - 1]
                x += desired_distance[node - 1] * math.cos(angle)
                y += desired_distance[node - 1] * math.sin(angle)
                node = parents[node]
            desired[j, 0], desired[j, 1] = x, y
        mean_x = mean_y = mean_u = mean_v = 0.0
        for j in range(robots):
            mean_x += point[b, j, 0]
            mean_y += point[b, j, 1]
            mean_u += desired[j, 0]
            mean_v += desired[j, 1]
        mean_x, mean_y = mean_x / robots, mean_y / robots
        mean_u, mean_v = mean_u / robots, mean_v / robots
        real = imaginary = 0.0  # <y, x> with the landmarks as complex numbers
        for j in range(robots):
            x0, x1 = point[b, j, 0] - mean_x, point[b, j, 1] - mean_y
            y0, y1 = desired[j, 0] - mean_u, desired[j, 1] - mean_v
            real += y0 * x0 + y1 * x1
            imaginary += y0 * x1 - y1 * x0
        magnitude = math.hypot(real, imaginary)
        c, s = (real / magnitude, imaginary / magnitude) if magnitude > 0.0 else (1.0, 0.0)
        squared = 0.0  # the residual |x − e^{iα} y|, exact near 0
        for j in range(robots):
            x0, x1 = point[b, j, 0] - mean_x, point[b, j, 1] - mean_y
            y0, y1 = desired[j, 0] - mean_u, desired[j, 1] - mean_v
            squared += (x0 - (c * y0 - s * y1)) ** 2 + (x1 - (s * y0 + c * y1)) ** 2
        out[b] = math.sqrt(squared)
    return out


NO_TERMINATION, DIVERGED, COLLISION, FORMATION_BROKEN = 0, 1, 2, 3
"""Termination codes of :func:`step_outcome`; where several apply the first wins."""
TERMINATION_NAMES = (None, "diverged", "collision", "formation_broken")
"""``info["termination"]`` of each code."""


@njit(cache=True)
def step_outcome(
    motion, errors, parents, desired_distance, desired_bearing, learners, collision_radius,
    broken_distance, diverged, steps, max_steps, actions, weights, penalty_distance, team,
    distortion, distance_error, bearing_error, code, terms, rewards,
):  # fmt: skip
    """One control step's outcome from the buffers of :func:`formation_env.measure.measure`,
    for the followers ``learners`` (indices into the followers), into the last six arrays
    (see :func:`outputs`): d_P (B,), e_l, e_ψ (B, F_learn), termination code (B,), reward
    terms (B, F_learn, 5), rewards (B, F_learn). ``collision_radius`` < 0 switches
    collisions off (robot discs of that radius around the reference points overlap: gap <
    2 radius); the formation is broken when d_P > ``broken_distance`` (inf: never).
    ``weights`` = (w_p, w_l, w_ψ, w_u, termination scale); a terminating formation's penalty
    is termination · w_p · ``penalty_distance`` · (steps left), see reward.RewardWeights."""
    batch, robots = motion.shape[0], motion.shape[1]
    point = motion[:, :, LOOK_AHEAD : LOOK_AHEAD + 2]
    distortion[:] = procrustes(
        point, motion[:, :, HEADING], parents, desired_distance, desired_bearing
    )
    code[:] = NO_TERMINATION
    penalty = np.zeros(batch)
    for b in range(batch):
        for i in range(learners.size):
            f = learners[i]
            distance_error[b, i] = errors[b, f, DISTANCE] - desired_distance[f]
            bearing_error[b, i] = wrap(errors[b, f, BEARING] - desired_bearing[f])
        collided = False
        if collision_radius >= 0.0:
            for j in range(robots):
                for k in range(j + 1, robots):
                    dx = motion[b, j, POSITION] - motion[b, k, POSITION]
                    dy = motion[b, j, POSITION + 1] - motion[b, k, POSITION + 1]
                    collided = collided or math.hypot(dx, dy) < 2.0 * collision_radius
        if diverged[b]:
            code[b] = DIVERGED
        elif collided:
            code[b] = COLLISION
        elif distortion[b] > broken_distance:
            code[b] = FORMATION_BROKEN
        if code[b] != NO_TERMINATION:
            left = max(max_steps - steps[b], 0)
            penalty[b] = weights[4] * weights[0] * penalty_distance * left
    terms_kernel(
        weights[0], weights[1], weights[2], weights[3], distortion, distance_error,
        bearing_error, actions, penalty, team, terms, rewards,
    )  # fmt: skip


def outputs(batch: int, learners: int, observation_size: int) -> tuple[np.ndarray, ...]:
    """Fresh output arrays of :func:`observe_and_score`: observations (B, F_learn, n) float32
    (n = 0: not built there), d_P (B,), e_l, e_ψ (B, F_learn), termination code (B,) int64,
    reward terms (B, F_learn, 5), rewards (B, F_learn). (Filling arrays passed in costs less
    than returning new ones from numba: ~0.2 against ~0.5 µs an array.)"""
    size = observation_size
    return (
        np.empty((batch, learners if size else 0, size), dtype=np.float32),
        np.empty(batch),
        np.empty((batch, learners)),
        np.empty((batch, learners)),
        np.empty(batch, dtype=np.int64),
        np.empty((batch, learners, 5)),
        np.empty((batch, learners)),
    )


@njit(cache=True)
def observe_and_score(
    plant, state, last_action, applied_torque, mu, params, parents, motion, errors,
    desired_distance, desired_bearing, model, slip_signals, mu_estimate, observe, learners,
    limit, collision_radius, broken_distance, diverged, steps, max_steps, actions, weights,
    penalty_distance, team, observations, distortion, distance_error, bearing_error, code,
    terms, rewards,
):  # fmt: skip
    """After a control step, in ONE call: :func:`formation_env.measure.measure` into the
    buffers ``motion`` and ``errors``, the learners' float32 observations
    (:func:`formation_env.measure.learner_observations`, ``model`` = (d, r, b, v_eps); only
    when ``observe``) and :func:`step_outcome`, into the arrays of :func:`outputs`."""
    measure(plant, state, last_action, applied_torque, mu, params, parents, motion, errors)
    if observe:
        learner_observations(
            motion, errors, parents, desired_distance, desired_bearing, plant, model[0],
            model[1], model[2], model[3], slip_signals, mu_estimate, learners, limit,
            observations,
        )  # fmt: skip
    step_outcome(
        motion, errors, parents, desired_distance, desired_bearing, learners, collision_radius,
        broken_distance, diverged, steps, max_steps, actions, weights, penalty_distance, team,
        distortion, distance_error, bearing_error, code, terms, rewards,
    )  # fmt: skip
