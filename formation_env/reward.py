"""Per-follower reward (docs/environment.md): −w_p·d_P − w_l·|e_l| − w_ψ·|e_ψ| − w_u·‖u‖²."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import astuple, dataclass, fields

import numpy as np
from numba import njit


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


REWARD_TERMS = tuple(f.name for f in fields(RewardWeights))
"""The built-in reward terms, one per weight, in the batched ``info["reward_terms"]`` order."""
PROCRUSTES, DISTANCE, BEARING, EFFORT, TERMINATION = (REWARD_TERMS.index(n) for n in (
    "procrustes", "distance", "bearing", "effort", "termination"))  # fmt: skip
REWARD_RECORD = np.dtype([(name, "f8") for name in REWARD_TERMS] + [("team", "?")])
"""The named bundle the compiled step reads: the weights (by name) and the team flag."""


def reward_record(weights: RewardWeights, team: bool = False) -> np.ndarray:
    """A read-only one-element :data:`REWARD_RECORD` of ``weights`` and ``team``."""
    record = np.zeros(1, dtype=REWARD_RECORD)
    record[0] = (*astuple(weights), team)
    record.setflags(write=False)
    return record


BROKEN_DISTANCE_WHEN_OFF = 10.0
"""D of the termination penalty when the scenario has no formation_broken_distance, m."""


def compute(
    weights: RewardWeights,
    procrustes: np.ndarray,
    distance_error: np.ndarray,
    bearing_error: np.ndarray,
    actions: np.ndarray,
    terminated_steps_left: np.ndarray | None = None,
    broken_distance: float | None = None,
    team: bool = False,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """(terms, rewards): each term (B, F), already weighted and signed, and the rewards (B, F),
    their sum (``team``: its mean over the followers). ``procrustes`` is (B,), the errors
    (B, F), ``actions`` (B, F, 2) normalised; ``terminated_steps_left`` (B,) the control steps
    left for formations that terminated this step (0 otherwise)."""
    steps_left = (
        np.zeros(len(procrustes)) if terminated_steps_left is None else terminated_steps_left
    )
    scale = BROKEN_DISTANCE_WHEN_OFF if broken_distance is None else broken_distance
    penalty = weights.termination * weights.procrustes * scale * np.asarray(steps_left, float)
    distance_error = np.asarray(distance_error, float)
    terms, rewards = np.empty((*distance_error.shape, 5)), np.empty(distance_error.shape)
    terms_kernel(
        reward_record(weights, team), np.asarray(procrustes, float), distance_error,
        np.asarray(bearing_error, float), np.asarray(actions, float), penalty, terms, rewards,
    )  # fmt: skip
    return RewardTerms(terms), rewards


class RewardTerms(Mapping):
    """Read-only mapping term name → (B, F) array over ONE (B, F, K) array (``array``, the
    terms in ``names`` order: REWARD_TERMS, then the user's extra terms), so that building it
    costs nothing per step."""

    def __init__(self, array: np.ndarray, names: tuple[str, ...] = REWARD_TERMS) -> None:
        self.array = array
        self.names = names

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.array[..., self.names.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)


@njit(cache=True)
def terms_kernel(reward, procrustes, distance_error, bearing_error, actions, penalty, terms,
                 rewards):  # fmt: skip
    """Fills ``terms`` (B, F, 5), the built-in terms in REWARD_TERMS order, and ``rewards``
    (B, F), their sum (compiled; also called inside outcome.step_outcome). ``reward`` is a
    :data:`REWARD_RECORD`."""
    w = reward[0]
    batch, followers = distance_error.shape
    for b in range(batch):
        for f in range(followers):
            t = terms[b, f]
            t[PROCRUSTES] = -w.procrustes * procrustes[b]
            t[DISTANCE] = -w.distance * abs(distance_error[b, f])
            t[BEARING] = -w.bearing * abs(bearing_error[b, f])
            t[EFFORT] = -w.effort * (actions[b, f, 0] ** 2 + actions[b, f, 1] ** 2)
            t[TERMINATION] = -penalty[b]
            rewards[b, f] = t[0] + t[1] + t[2] + t[3] + t[4]
        if w.team:
            mean = rewards[b].mean()
            rewards[b, :] = mean
