"""Per-follower reward (SPEC §7): −w_p·d_P − w_l·|e_l| − w_ψ·|e_ψ| − w_u·‖u‖², term by term."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (per control step). ``u`` is the NORMALISED action in
    [−1, 1]² (torques / τ_max, or (v / v_max, ω / ω_max))."""

    procrustes: float = 1.0
    """w_p, per metre of the formation's Procrustes distance d_P."""
    distance: float = 0.5
    """w_l, per metre of |l − l_d|."""
    bearing: float = 0.5
    """w_ψ, per radian of |wrap(ψ − ψ_d)|."""
    effort: float = 0.01
    """w_u, per unit of ‖u‖²."""
    termination: float = 1.0
    """Scale of the termination penalty. On the step an episode terminates (formation broken,
    collision, divergence) every follower gets −termination · w_p · D · (control steps left
    until the time limit), D = the scenario's formation_broken_distance (10 m when off): as if
    the formation stayed broken at D until the time limit. All other terms are ≤ 0, so without
    it ending an episode early would PAY; with it, it never does (docs/training.md)."""

    def __post_init__(self) -> None:
        for name in ("procrustes", "distance", "bearing", "effort", "termination"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(
                    f"RewardWeights.{name} = {value!r} is outside the allowed range [0, inf)"
                )


REWARD_TERMS = ("procrustes", "distance", "bearing", "effort", "termination")
BROKEN_DISTANCE_WHEN_OFF = 10.0
"""D of the termination penalty when the scenario has no formation_broken_distance, m."""


def reward_terms(
    weights: RewardWeights,
    procrustes: np.ndarray,
    distance_error: np.ndarray,
    bearing_error: np.ndarray,
    actions: np.ndarray,
    terminated_steps_left: np.ndarray | None = None,
    broken_distance: float | None = None,
) -> dict[str, np.ndarray]:
    """Each term (B, F), already weighted and signed (they sum to the reward). ``procrustes``
    is (B,), the errors (B, F), ``actions`` (B, F, 2) normalised; ``terminated_steps_left``
    (B,) the control steps left for formations that terminated this step (0 otherwise)."""
    shape = distance_error.shape
    steps_left = np.zeros(shape[0]) if terminated_steps_left is None else terminated_steps_left
    scale = BROKEN_DISTANCE_WHEN_OFF if broken_distance is None else broken_distance
    penalty = weights.termination * weights.procrustes * scale * steps_left
    return {
        "procrustes": np.broadcast_to(-weights.procrustes * procrustes[:, None], shape).copy(),
        "distance": -weights.distance * np.abs(distance_error),
        "bearing": -weights.bearing * np.abs(bearing_error),
        "effort": -weights.effort * np.sum(actions**2, axis=-1),
        "termination": np.broadcast_to(-penalty[:, None], shape).astype(float),
    }


def total(terms: dict[str, np.ndarray], team: bool) -> np.ndarray:
    """(B, F) rewards: the sum of the terms, or its mean over the followers (team mode)."""
    reward = sum(terms[name] for name in REWARD_TERMS)
    if team:
        reward = np.broadcast_to(reward.mean(axis=1, keepdims=True), reward.shape).copy()
    return reward
