"""User extensions without editing kernels: extra observation entries and extra reward terms.

A term is a function of the batched :class:`~formation_env.observe.FormationView` after each
control step, for EVERY follower of every formation (the env keeps the learners' rows):

    import numpy as np
    from formation_env import parallel_env
    from formation_env.hooks import ObservationTerm, RewardTerm

    def speed_error(view):  # (B, F, 1): own v0 minus the leader's desired speed
        return (view.forward_speed[:, 1:] - view.leader_speed[:, None])[..., None]

    speed = ObservationTerm("speed_error", speed_error, meaning="v0 − v_L,desired", unit="m/s")
    spin = RewardTerm("spin", lambda view: -0.1 * np.abs(view.turn_rate[:, 1:]))
    env = parallel_env("paper_b_mu07", extra_observations=(speed,), extra_rewards=(spin,))

- :class:`ObservationTerm`: ``function(view) → (B, F, size)``; its entries are appended to the
  observation, after every built-in block (declared in :mod:`formation_env.observation_spec`),
  named ``name`` (``name_0 …`` when ``size > 1``), finite-clipped like the rest.
- :class:`RewardTerm`: ``function(view) → (B, F)``, already weighted and signed; added to each
  follower's reward (``team_reward``: the followers' mean) and reported under ``name`` in
  ``info["reward_<name>"]``.

With ``compiled=True`` the function is a numba ``@njit`` function with the compiled signature
``function(sim, motion, errors, out)`` — ``sim`` a :class:`formation_env.sim.SimArrays`, the
measurement buffers of :mod:`formation_env.measure` and the output to fill, (B, F, size) or
(B, F) — and it is FUSED into the env's one compiled call after the physics (one compiled
step per env, built when the env is constructed: a compile of a few seconds, no per-step
dispatch). docs/extending.md shows both kinds and benchmarks/hooks.py what each costs a step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit

from formation_env.measure import finite
from formation_env.observation_spec import ObservationField


@dataclass(frozen=True)
class ObservationTerm:
    """Extra observation entries: ``function(view) → (B, F, size)`` (or, ``compiled``, a numba
    function ``(sim, motion, errors, out (B, F, size)) → None``)."""

    name: str
    function: Callable[..., Any]
    size: int = 1
    meaning: str = "a user's observation entry"
    unit: str = "—"
    compiled: bool = False

    def __post_init__(self) -> None:
        _check(self, "ObservationTerm")
        if not (isinstance(self.size, int) and 1 <= self.size <= 1000):
            raise ValueError(f"ObservationTerm.size = {self.size!r} is outside [1, 1000]")

    def fields(self) -> tuple[ObservationField, ...]:
        names = [self.name] if self.size == 1 else [f"{self.name}_{i}" for i in range(self.size)]
        return tuple(ObservationField(n, self.meaning, self.unit, "extra") for n in names)


@dataclass(frozen=True)
class RewardTerm:
    """An extra reward term: ``function(view) → (B, F)``, weighted and signed (or, ``compiled``,
    a numba function ``(sim, motion, errors, out (B, F)) → None``)."""

    name: str
    function: Callable[..., Any]
    compiled: bool = False

    def __post_init__(self) -> None:
        _check(self, "RewardTerm")


def _check(term: ObservationTerm | RewardTerm, kind: str) -> None:
    if not (isinstance(term.name, str) and term.name.isidentifier()):
        raise ValueError(f"{kind}.name = {term.name!r} must be an identifier")
    if not callable(term.function):
        raise ValueError(f"{kind}.function = {term.function!r} is not callable")
    if term.compiled and not hasattr(term.function, "py_func"):
        raise ValueError(
            f"{kind} {term.name!r}: compiled=True needs a numba @njit function "
            "(sim, motion, errors, out)"
        )


def check_terms(
    observations: Sequence[ObservationTerm], rewards: Sequence[RewardTerm], builtin: Sequence[str]
) -> None:
    """Types, and names unique and not shadowing a built-in entry or reward term."""
    for kind, terms, cls in (
        ("extra_observations", observations, ObservationTerm),
        ("extra_rewards", rewards, RewardTerm),
    ):
        for term in terms:
            if not isinstance(term, cls):
                raise ValueError(f"EnvConfig.{kind}: {term!r} is not a {cls.__name__}")
    names = [f.name for t in observations for f in t.fields()] + [t.name for t in rewards]
    clash = sorted({n for n in names if names.count(n) > 1} | (set(names) & set(builtin)))
    if clash:
        raise ValueError(f"extra observation/reward names {clash} are used twice or built in")


def evaluate(terms: Sequence[Any], view: Any, shape: tuple[int, ...]) -> list[np.ndarray]:
    """The numpy terms' outputs on ``view``, each checked against its expected ``shape`` (B, F)
    plus its size for observation terms."""
    out = []
    for term in terms:
        expected = (*shape, term.size) if isinstance(term, ObservationTerm) else shape
        value = np.asarray(term.function(view), dtype=float)
        if value.shape != expected:
            raise ValueError(
                f"{type(term).__name__} {term.name!r} returned shape {value.shape}; "
                f"expected {expected} (B formations, F followers[, size])"
            )
        out.append(value)
    return out


def on_view(
    terms: Sequence[Any], arrays: Any, view: Any, buffer: np.ndarray, computed: bool
) -> list[np.ndarray]:
    """Every term's output on ``view``, in order: a numpy term is called on the view, a
    compiled one fills ``buffer`` (its output array) from the simulator's ``arrays`` and the
    view's buffers — unless ``computed`` (the fused step already filled it for this view)."""
    out = []
    for term in terms:
        if term.compiled:
            if not computed:
                term.function(arrays, view.motion, view.errors, buffer)
            out.append(buffer)
        else:
            out += evaluate([term], view, view.distance.shape)
    return out


@njit(cache=True)
def _nothing(sim, motion, errors, out):
    """The hook of a fused step without a compiled term of that kind."""


@njit(cache=True)
def append_observations(extra, learners, first, limit, observations):
    """Copy the learners' rows of ``extra`` (B, F, k) into ``observations[..., first:]``,
    finite-clipped to ±limit as every entry is."""
    for b in range(observations.shape[0]):
        for i in range(learners.size):
            for k in range(extra.shape[2]):
                observations[b, i, first + k] = finite(extra[b, learners[i], k], limit)


@njit(cache=True)
def append_reward(extra, learners, team, terms, rewards):
    """The learners' rows of one extra reward term ``extra`` (B, F) into the last column of
    ``terms`` (B, F_learn, 6) and onto ``rewards`` (B, F_learn) (``team``: their mean)."""
    column = terms.shape[2] - 1
    for b in range(rewards.shape[0]):
        mean = 0.0
        for i in range(learners.size):
            value = extra[b, learners[i]]
            terms[b, i, column] = value
            mean += value
        mean /= learners.size
        for i in range(learners.size):
            rewards[b, i] += mean if team else terms[b, i, column]


@lru_cache(maxsize=32)
def fused_step(
    observation_hook: Callable | None, reward_hook: Callable | None, finish: bool = False
) -> Callable:
    """The env's compiled post-step call with the compiled hooks fused in: ``step(sim, motion,
    errors, options, observe, learners, actions, limits, reward, out, extra)`` runs
    :func:`formation_env.outcome.observe_and_score`, then ``observation_hook(sim, motion,
    errors, extra[0])`` and ``reward_hook(sim, motion, errors, extra[1])``. With ``finish``
    (every extra term is compiled) it also appends their values to ``out``: the learners'
    entries after the built-in ones (when ``observe``) and the reward term as the last column
    of the terms, added to the rewards. Compiled once per process and set of hooks (a closure:
    not cached on disk)."""
    from formation_env.measure import observation_size
    from formation_env.outcome import observe_and_score

    observe_hook = _nothing if observation_hook is None else observation_hook
    score_hook = _nothing if reward_hook is None else reward_hook
    observed, scored = observation_hook is not None, reward_hook is not None

    @njit
    def step(sim, motion, errors, options, observe, learners, actions, limits, reward, out,
             extra):  # fmt: skip
        observe_and_score(sim, motion, errors, options, observe, learners, actions, limits,
                          reward, out)  # fmt: skip
        observe_hook(sim, motion, errors, extra[0])
        score_hook(sim, motion, errors, extra[1])
        if finish and observed and observe:
            first = observation_size(options[0])
            append_observations(extra[0], learners, first, options[0].limit, out.observations)
        if finish and scored:
            append_reward(extra[1], learners, reward[0].team, out.terms, out.rewards)

    return step
