"""Followers that see each other: the k nearest other robots as observation entries.

The built-in observation relates a follower to its direct leader only, so follower–follower
collisions are not observable. :func:`neighbours` is an observation term
(:class:`~formation_env.hooks.ObservationTerm`: numpy, or compiled and fused into the env's
step) with, for each follower, the ``k`` nearest
OTHER robots of its formation (the leader included) by the distance of their reference points
— the points the collision rule uses — nearest first, each as 4 entries in the follower's body
frame (x forward, y to its left):

    Δx, Δy   the neighbour's position relative to the follower's reference point, m;
    Δvx, Δvy its velocity relative to the follower's, m/s.

With fewer than ``k`` other robots the missing neighbours read (PAD_DISTANCE, 0, 0, 0): far
ahead and at rest relative to the follower, never a phantom robot next to it.

    from formation_env import parallel_env
    from formation_env.neighbours import neighbours
    env = parallel_env("random", extra_observations=(neighbours(2),))   # +8 entries
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from formation_env.hooks import ObservationTerm
from formation_env.measure import HEADING, POSITION, VELOCITY

PAD_DISTANCE = 100.0
"""Δx of a missing neighbour (fewer than k other robots), m."""
ENTRIES = 4
"""Entries per neighbour: Δx, Δy, Δvx, Δvy."""


def neighbours_numpy(view, k: int) -> np.ndarray:
    """(B, F, 4k): the k nearest other robots of each follower (module docstring)."""
    position, velocity, heading = view.position, view.velocity, view.heading
    batch, robots = position.shape[:2]
    followers = robots - 1
    out = np.zeros((batch, followers, ENTRIES * k))
    out[..., 0::ENTRIES] = PAD_DISTANCE
    for f in range(followers):
        me = f + 1
        others = np.array([r for r in range(robots) if r != me], dtype=int)
        offset = position[:, others] - position[:, me : me + 1]  # (B, R-1, 2) world frame
        relative = velocity[:, others] - velocity[:, me : me + 1]
        order = np.argsort(np.hypot(offset[..., 0], offset[..., 1]), axis=1, kind="stable")
        c, s = np.cos(heading[:, me])[:, None], np.sin(heading[:, me])[:, None]
        for i in range(min(k, others.size)):
            pick = order[:, i]
            d = offset[np.arange(batch), pick]
            v = relative[np.arange(batch), pick]
            block = out[:, f, ENTRIES * i : ENTRIES * (i + 1)]
            block[:, 0] = c[:, 0] * d[:, 0] + s[:, 0] * d[:, 1]
            block[:, 1] = -s[:, 0] * d[:, 0] + c[:, 0] * d[:, 1]
            block[:, 2] = c[:, 0] * v[:, 0] + s[:, 0] * v[:, 1]
            block[:, 3] = -s[:, 0] * v[:, 0] + c[:, 0] * v[:, 1]
    return out


@njit(cache=True)
def neighbours_compiled(sim, motion, errors, out):
    """:func:`neighbours_numpy` on the measurement buffers, into ``out`` (B, F, 4k)."""
    batch, robots = motion.shape[0], motion.shape[1]
    k = out.shape[2] // 4
    distance = np.empty(robots)
    for b in range(batch):
        for f in range(out.shape[1]):
            me = f + 1
            x0, y0 = motion[b, me, POSITION], motion[b, me, POSITION + 1]
            for r in range(robots):
                dx, dy = motion[b, r, POSITION] - x0, motion[b, r, POSITION + 1] - y0
                distance[r] = math.hypot(dx, dy) if r != me else math.inf
            order = np.argsort(distance, kind="mergesort")  # stable, as the numpy twin
            c, s = math.cos(motion[b, me, HEADING]), math.sin(motion[b, me, HEADING])
            for i in range(k):
                row = 4 * i
                if i >= robots - 1:
                    out[b, f, row], out[b, f, row + 1] = PAD_DISTANCE, 0.0
                    out[b, f, row + 2], out[b, f, row + 3] = 0.0, 0.0
                    continue
                r = order[i]
                dx, dy = motion[b, r, POSITION] - x0, motion[b, r, POSITION + 1] - y0
                vx = motion[b, r, VELOCITY] - motion[b, me, VELOCITY]
                vy = motion[b, r, VELOCITY + 1] - motion[b, me, VELOCITY + 1]
                out[b, f, row], out[b, f, row + 1] = c * dx + s * dy, -s * dx + c * dy
                out[b, f, row + 2], out[b, f, row + 3] = c * vx + s * vy, -s * vx + c * vy


def neighbours(k: int = 2, compiled: bool = True) -> ObservationTerm:
    """The observation term of the ``k`` nearest other robots (4k entries per follower),
    compiled (fused into the env's step) or numpy (what a :class:`agents.LearnedPolicy` takes:
    pass ``neighbours(k, compiled=False)`` to it)."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= 64:
        raise ValueError(f"neighbours: k = {k!r} must be an integer in [1, 64]")
    k = int(k)
    meaning = (
        f"the {k} nearest other robots, nearest first, each (Δx forward, Δy left, Δvx, Δvy) in "
        "the follower's frame"
    )
    function = neighbours_compiled if compiled else (lambda view: neighbours_numpy(view, k))
    return ObservationTerm("neighbour", function, ENTRIES * k, meaning, "m, m/s", compiled)
