"""Example user terms for :mod:`formation_env.hooks`, each as a numpy function of the view and
as its compiled twin (the tests, the benchmark and docs/extending.md use them)."""

from __future__ import annotations

import numpy as np
from numba import njit

from formation_env.hooks import ObservationTerm, RewardTerm
from formation_env.measure import FORWARD_SPEED, TURN_RATE


def own_motion(view) -> np.ndarray:
    """(B, F, 2) each follower's forward speed v0 (m/s) and turn rate φ̇ (rad/s)."""
    return np.stack([view.forward_speed[:, 1:], view.turn_rate[:, 1:]], axis=-1)


def spin(view) -> np.ndarray:
    """(B, F) −0.1·|φ̇|: a penalty on turning."""
    return -0.1 * np.abs(view.turn_rate[:, 1:])


@njit(cache=True)
def own_motion_compiled(sim, motion, errors, out):
    """:func:`own_motion` on the measurement buffers, into ``out`` (B, F, 2)."""
    for b in range(motion.shape[0]):
        for f in range(out.shape[1]):
            out[b, f, 0] = motion[b, f + 1, FORWARD_SPEED]
            out[b, f, 1] = motion[b, f + 1, TURN_RATE]


@njit(cache=True)
def spin_compiled(sim, motion, errors, out):
    """:func:`spin` on the measurement buffers, into ``out`` (B, F)."""
    for b in range(motion.shape[0]):
        for f in range(out.shape[1]):
            out[b, f] = -0.1 * abs(motion[b, f + 1, TURN_RATE])


NUMPY = {
    "extra_observations": (ObservationTerm("own_motion", own_motion, 2),),
    "extra_rewards": (RewardTerm("spin", spin),),
}
"""Env options with the numpy terms."""
COMPILED = {
    "extra_observations": (ObservationTerm("own_motion", own_motion_compiled, 2, compiled=True),),
    "extra_rewards": (RewardTerm("spin", spin_compiled, compiled=True),),
}
"""Env options with the compiled twins, fused into the env's compiled step."""
