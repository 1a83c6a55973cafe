"""Batched episodes: what every RL face (PettingZoo, Gymnasium, SB3 VecEnv) shares.

:class:`FormationEpisodes` owns ONE BatchSim of B formations, the scripted leader (a baseline
resolved by name, lazily), the observation noise/delay and the reward and episode-end rules.
It speaks arrays: ``reset(seed, mask) → obs (B, F, n)`` and ``step(actions (B, F, 2)) →
StepResult``. The faces turn these into dicts or vectors and decide about auto-reset.
"""

from __future__ import annotations

import copy
import functools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from formation_env import estimation, hooks, measure, observation_spec, outcome, sensing
from formation_env import reward as reward_module
from formation_env.compiled_call import FixedTypes
from formation_env.geometry import wrap_angle
from formation_env.measure import finite
from formation_env.observe import (
    FormationView,
    follower_observations,
    formation_view,
    measured_view,
    measurement_buffers,
    snapshot_view,
    view_parts,
)
from formation_env.scenario import Scenario
from formation_env.sim import BatchSim

ACTION_TYPES = ("torque", "unicycle")
TERMINATIONS = outcome.TERMINATION_NAMES[1:]  # ("diverged", "collision", "formation_broken")
OBSERVATION_LIMIT = 1e6
"""Observations are clipped to ±this so that they are always finite (documented)."""


@dataclass(frozen=True)
class EnvConfig:
    """Options of the RL faces (everything that is not the scenario itself)."""

    action_type: str | None = None
    """"torque" (normalised wheel torques) or "unicycle" (normalised (v, ω) commands tracked
    by the inner PI loop); None: "unicycle" on the kinematic plant, "torque" otherwise."""
    reward: reward_module.RewardWeights = field(default_factory=reward_module.RewardWeights)
    team_reward: bool = False
    """Every follower gets the mean of the followers' rewards."""
    slip_signals: bool = False
    """Append the slip ratios and slip angle to the observation."""
    true_mu: bool = False
    """Append the TRUE μ under the robot to the observation (privileged information: a real
    robot does not know it; see ``estimated_mu``)."""
    estimated_mu: bool = False
    """Append each follower's own online estimate μ̂ (formation_env.estimation: encoders, an
    IMU and a ground-speed sensor with the estimator's default noise, seeded by reset)."""
    mu_estimate: bool | None = None
    """Deprecated name of ``true_mu`` (it always appended the true μ): accepted with a
    FutureWarning."""
    observation_noise: float = 0.0
    """Std of Gaussian noise added to every observation entry (seeded by reset)."""
    observation_delay: int = 0
    """Observations are this many control steps old."""
    leader_policy: str | None = None
    """Baseline driving the leader; None: the scenario's ``leader_policy``."""
    residual: str | None = None
    """Residual learning: the learners' actions are ADDED to this follower baseline's action
    (``action_scale`` × action + the baseline's torque or command); the action type is the
    baseline's, and the baseline's normalised action is appended to the observation. The
    baseline acts once per observed view (on a partial reset a copy of it acts for the reset
    formations, so a stateful law is not advanced twice). None: the actions alone drive the
    followers."""
    residual_scale: float = 1.0
    """With ``residual``: the learner's action is scaled by this (in (0, 1]) before it is
    added, bounding how far the learner can move away from the baseline."""
    action_delay: int = 0
    """Actuation delay: the learners' commands reach the plant this many control steps late
    (the delay line starts filled with the first command of the episode)."""
    extra_observations: tuple[hooks.ObservationTerm, ...] = ()
    """The user's observation entries, appended after the built-in ones (formation_env.hooks)."""
    extra_rewards: tuple[hooks.RewardTerm, ...] = ()
    """The user's reward terms, added to each follower's reward (formation_env.hooks)."""

    def __post_init__(self) -> None:
        if self.mu_estimate is not None:
            warnings.warn(
                "EnvConfig.mu_estimate is renamed true_mu (it is the true μ under the robot); "
                "for the robot's own online estimate use estimated_mu",
                FutureWarning,  # shown by default: the callers are the faces, not user code
                stacklevel=3,
            )
            object.__setattr__(self, "true_mu", bool(self.true_mu or self.mu_estimate))
            object.__setattr__(self, "mu_estimate", None)
        if self.action_type is not None and self.action_type not in ACTION_TYPES:
            raise ValueError(
                f"EnvConfig.action_type = {self.action_type!r} is not one of {list(ACTION_TYPES)}"
            )
        if isinstance(self.reward, dict):
            object.__setattr__(self, "reward", reward_module.RewardWeights(**self.reward))
        if not (math.isfinite(self.observation_noise) and self.observation_noise >= 0):
            raise ValueError(
                f"EnvConfig.observation_noise = {self.observation_noise!r} is outside [0, inf)"
            )
        if not (math.isfinite(self.residual_scale) and 0.0 < self.residual_scale <= 1.0):
            raise ValueError(
                f"EnvConfig.residual_scale = {self.residual_scale!r} is outside (0, 1]"
            )
        for name in ("extra_observations", "extra_rewards"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        hooks.check_terms(
            self.extra_observations,
            self.extra_rewards,
            observation_spec.names(True, True, True) + reward_module.REWARD_TERMS,
        )
        for name in ("observation_delay", "action_delay"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 0 <= value <= 1000):
                raise ValueError(f"EnvConfig.{name} = {value!r} is outside [0, 1000]")


CONFIG_FIELDS = tuple(f.name for f in fields(EnvConfig))


def merge_rows(target: Any, source: Any, rows: np.ndarray, batch: int, seen=None) -> None:
    """Copy rows ``rows`` of every per-formation array of ``source`` (a copy of ``target`` that
    acted since) into ``target``, in place: arrays whose first axis is the batch, inside
    attributes, tuples, lists and nested objects. Random generators are left alone: a partial
    reset must not shift the noise of the formations it does not reset."""
    if isinstance(target, np.ndarray):
        if target.ndim and target.shape[0] == batch and target.flags.writeable:
            target[rows] = source[rows]
        return
    seen = set() if seen is None else seen
    if id(target) in seen:
        return
    seen.add(id(target))
    if isinstance(target, tuple | list):
        for mine, theirs in zip(target, source, strict=True):
            merge_rows(mine, theirs, rows, batch, seen)
        return
    if (
        isinstance(target, np.random.Generator)
        or callable(target)
        or not hasattr(target, "__dict__")
    ):
        return
    for name, value in vars(target).items():
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == batch:
            if not value.flags.writeable:  # replace a read-only array by a merged copy
                merged = value.copy()
                merged[rows] = getattr(source, name)[rows]
                setattr(target, name, merged)
                continue
        merge_rows(value, getattr(source, name), rows, batch, seen)


class ActionTypeError(TypeError, ValueError):
    """Actions that are not real numbers (strings, complex, objects) or not in the
    container a face expects: a ``TypeError``, and a ``ValueError`` as every bad action."""


REAL_KINDS = "iuf"
"""numpy dtype kinds accepted as actions: signed and unsigned integers, floats."""


def real_actions(value: Any, who: str) -> np.ndarray:
    """``value`` as a float array if it holds real numbers; else ``ActionTypeError`` naming
    ``who`` (a numeric string or a complex number is not silently converted)."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value  # the common case, checked first (a hot path at batch 1)
    array = np.asarray(value)
    if array.dtype.kind not in REAL_KINDS:
        raise ActionTypeError(
            f"action of {who} must be real numbers (ints or floats); got dtype {array.dtype}: "
            f"{value!r}"
        )
    return array.astype(float, copy=False)


class UnknownOptionError(TypeError, ValueError):
    """An unknown keyword argument of an env constructor: a ``TypeError`` as Python raises for
    an unexpected keyword (libraries such as TorchRL probe optional arguments and catch it),
    and a ``ValueError`` as for every other bad option."""


def split_overrides(overrides: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Keyword overrides → (scenario fields, EnvConfig fields); unknown names raise listing
    the valid ones."""
    scenario_fields = {f.name for f in fields(Scenario)}
    unknown = sorted(set(overrides) - scenario_fields - set(CONFIG_FIELDS) - {"max_cycles"})
    if unknown:
        raise UnknownOptionError(  # Python's wording: libraries match it (TorchRL's GymEnv)
            f"got an unexpected keyword argument {unknown[0]!r} (unknown option(s) {unknown}); "
            f"valid scenario fields: {sorted(scenario_fields)}; "
            f"valid env options: {sorted(CONFIG_FIELDS)}; max_cycles (episode length in steps)"
        )
    config = {k: v for k, v in overrides.items() if k in CONFIG_FIELDS}
    return {k: v for k, v in overrides.items() if k not in config}, config


def check_formations(num_formations: Any) -> None:
    """``ValueError`` unless ``num_formations`` is a positive integer."""
    if (
        isinstance(num_formations, bool)
        or not isinstance(num_formations, int | np.integer)
        or num_formations < 1
    ):
        raise ValueError(f"num_formations = {num_formations!r} must be a positive integer")


def resolve(scenario: str | Scenario, overrides: dict[str, Any]) -> tuple[Scenario, EnvConfig]:
    """What every face builds from its ``scenario`` argument (a preset name, a .yaml/.json file
    or a Scenario) and its keyword overrides: the scenario with its fields changed and the
    EnvConfig. ``max_cycles`` (PettingZoo's name) is the episode length in env steps, applied
    after every other change (so with a ``sim`` override it counts the new control steps)."""
    from formation_env.presets import get as get_scenario

    base = get_scenario(scenario) if isinstance(scenario, str) else scenario
    overrides = dict(overrides)
    max_cycles = overrides.pop("max_cycles", None)
    changes, config = split_overrides(overrides)
    resolved = base.replace(**changes) if changes else base
    if max_cycles is not None:
        if isinstance(max_cycles, bool) or not (
            isinstance(max_cycles, int | np.integer) and 1 <= max_cycles <= 10**9
        ):
            raise ValueError(f"max_cycles = {max_cycles!r} is outside [1, 1e9] (env steps)")
        dt = resolved.sim.control_dt
        length = int(max_cycles) * dt
        given = changes.get("episode_length")
        if given is not None and int(round(given / dt)) != int(max_cycles):  # in steps
            raise ValueError(
                f"max_cycles = {max_cycles} and episode_length = {changes['episode_length']!r} "
                "disagree: give one of them"
            )
        resolved = resolved.replace(episode_length=length)
    return resolved, EnvConfig(**config)


def action_scale(robot: Any, action_type: str) -> np.ndarray:
    """(2,) what a normalised action of ``action_type`` is multiplied by: (τ_max, τ_max) N·m
    for "torque", (v_max m/s, ω_max rad/s) for "unicycle"."""
    if action_type == "torque":
        return np.array([robot.torque_max, robot.torque_max])
    return np.array([robot.speed_max, robot.turn_rate_max])


def finite_observations(observations: np.ndarray) -> np.ndarray:
    """float32 observations with NaN → 0 and every entry clipped to ±OBSERVATION_LIMIT."""
    observations = np.ascontiguousarray(observations, dtype=float)
    return _finite32(observations.reshape(-1), OBSERVATION_LIMIT).reshape(observations.shape)


@njit(cache=True)
def _finite32(values, limit):
    out = np.empty(values.size, dtype=np.float32)
    for i in range(values.size):
        out[i] = finite(values[i], limit)
    return out


@njit(cache=True)
def _clipped(actions):
    """A copy of the (finite) actions clipped to [−1, 1]."""
    return np.minimum(np.maximum(actions, -1.0), 1.0)


class StepResult(NamedTuple):
    observations: np.ndarray  # (B, F, n) float32
    rewards: np.ndarray  # (B, F)
    terminated: np.ndarray  # (B,) bool
    truncated: np.ndarray  # (B,) bool
    info: dict[str, Any]  # batched: procrustes (B,), distance_error, bearing_error (B, F),
    # reward_terms {term: (B, F)}, termination (B,) int code (TERMINATION_NAMES), time (B,)


def follower_infos(info: dict[str, Any], formation: int = 0) -> list[dict[str, Any]]:
    """One formation's per-follower info dicts from a batched ``StepResult.info``: d_P, own
    e_l and e_ψ, each reward term as ``reward_<name>`` (see :func:`reward_terms_of`), the
    termination code (an int: 0 none, 1 diverged,
    2 collision, 3 formation_broken; ``formation_env.TERMINATION_NAMES[code]`` is its name) and
    the time — plain numbers only, so that tensor libraries (TorchRL, RLlib) can spec them."""
    terms = info["reward_terms"]
    rows = terms.array[formation].tolist()
    distance = info["distance_error"][formation].tolist()
    bearing = info["bearing_error"][formation].tolist()
    procrustes, time = float(info["procrustes"][formation]), float(info["time"][formation])
    reason = int(info["termination"][formation])
    make = _info_maker(tuple(terms.names))
    return [
        make(procrustes, e_l, e_psi, reason, time, row)
        for e_l, e_psi, row in zip(distance, bearing, rows)  # noqa: B905 (F each)
    ]


_INFO_HEAD = ("procrustes", "distance_error", "bearing_error", "termination", "time")


@functools.lru_cache(maxsize=64)
def _info_maker(reward_names: tuple[str, ...]) -> Callable[..., dict[str, Any]]:
    """A function (procrustes, e_l, e_ψ, termination, time, terms row) → one agent's info dict,
    its keys in order (the reward terms last, as ``reward_<name>``). It is a dict display built
    for these names: ~2× faster than ``dict(zip(keys, values))``, which was a tenth of a
    PettingZoo step at batch 1."""
    keys = _INFO_HEAD + tuple(REWARD_PREFIX + name for name in reward_names)
    values = ("procrustes", "e_l", "e_psi", "reason", "time")
    values += tuple(f"row[{i}]" for i in range(len(reward_names)))
    body = ", ".join(f"{key!r}: {value}" for key, value in zip(keys, values, strict=True))
    return eval(f"lambda procrustes, e_l, e_psi, reason, time, row: {{{body}}}")  # noqa: S307


REWARD_PREFIX = "reward_"
"""A per-agent info holds each reward term under ``REWARD_PREFIX + name`` (flat numbers)."""


def reward_terms_of(info: dict[str, Any]) -> dict[str, float]:
    """{term name: value} of one agent's info dict (the ``reward_<name>`` entries)."""
    n = len(REWARD_PREFIX)
    return {k[n:]: v for k, v in info.items() if k.startswith(REWARD_PREFIX)}


class FormationEpisodes:
    """B formations with a scripted leader, stepped by the followers' normalised actions."""

    def __init__(
        self,
        scenario: Scenario,
        batch_size: int = 1,
        config: EnvConfig | None = None,
        learners: list[int] | None = None,
        teammates: str | None = None,
    ) -> None:
        """``learners``: the follower indices the caller's actions drive (default: all); the
        other followers are driven by the baseline named ``teammates``."""
        import baselines  # lazy: the core never imports the controllers at import time

        self.scenario = scenario
        self.config = config or EnvConfig()
        kinematic = scenario.plant == "kinematic"
        self.residual = None
        if self.config.residual is not None:
            self.residual = baselines.make(self.config.residual)
            self.residual.check_role("followers", self.config.residual)
            self.residual.check_plant(scenario.plant, scenario.name)
            wanted = self.config.action_type
            if wanted is not None and wanted != self.residual.action_type:
                raise ValueError(
                    f"EnvConfig.action_type = {wanted!r} differs from the residual baseline "
                    f"{self.config.residual!r}'s action type {self.residual.action_type!r}"
                )
        default_type = "unicycle" if kinematic else "torque"
        if self.residual is not None:
            default_type = self.residual.action_type
        self.action_type = self.config.action_type or default_type
        if kinematic and self.action_type == "torque":
            raise ValueError(
                "action_type 'torque' needs a dynamic plant; the kinematic plant takes only "
                "'unicycle' actions"
            )
        leader_name = self.config.leader_policy or scenario.leader_policy
        self.leader = baselines.make(leader_name, scenario=scenario)
        self.leader.check_role("leader", leader_name)
        self.leader.check_plant(scenario.plant, scenario.name)
        followers = scenario.num_followers
        self.learners = np.arange(followers) if learners is None else np.array(learners, np.int64)
        chosen = self.learners.tolist()
        if not chosen or not set(chosen) <= set(range(followers)) or len(set(chosen)) < len(chosen):
            raise ValueError(
                f"learners = {learners!r}: distinct follower indices in [0, {followers})"
            )
        self.learners.setflags(write=False)  # the compiled step indexes with it
        self.teammates = None
        if self.learners.size < followers:
            self.teammates = baselines.make(teammates or "lpsi_io")
            self.teammates.check_role("followers", teammates or "lpsi_io")
            self.teammates.check_plant(scenario.plant, scenario.name)
        types = [
            self.action_type if j in self.learners else self.teammates.action_type
            for j in range(followers)
        ]
        self.num_followers = int(self.learners.size)
        self.batch_size = batch_size
        self.sim = BatchSim(
            scenario, batch_size=batch_size, action_types=[self.leader.action_type] + types
        )
        robot = scenario.robot
        self.action_scale = action_scale(robot, self.action_type)
        config = self.config
        self.fields = observation_spec.fields(
            config.slip_signals, config.true_mu, self.residual is not None,
            [f for term in config.extra_observations for f in term.fields()],
            estimated_mu=config.estimated_mu,
        )  # fmt: skip
        self._estimator = None  # each follower's own μ estimator (the estimated_mu entry)
        if config.estimated_mu:
            if scenario.plant != "slip":
                raise ValueError(
                    f"EnvConfig.estimated_mu needs the 'slip' plant (μ is a traction "
                    f"parameter); scenario {scenario.name!r} has the {scenario.plant!r} plant"
                )
            self._estimator = estimation.SlipEstimator()
        self.observation_size = len(self.fields)
        self._base_size = len(observation_spec.fields(config.slip_signals, config.true_mu))
        self.reward_names = reward_module.REWARD_TERMS + tuple(t.name for t in config.extra_rewards)
        self._fused, self._extra, self._finish = self._fuse_compiled_terms(
            batch_size, scenario.num_followers
        )
        # every argument of the post-step call is built here with fixed types: skip re-typing
        self._step_call = FixedTypes(self._fused or outcome.observe_and_score)
        delay = self.config.observation_delay
        self._history = np.zeros(  # the observation delay line (none without a delay)
            (delay + 1, batch_size, self.num_followers, len(self.fields)) if delay else (0,),
            dtype=np.float32,
        )
        self._noise = np.random.default_rng()
        # the scenario's sensors (every policy reads through them) and command delays
        noise = scenario.sensor_noise
        self._sensing = sensing.Sensing(self.sim, noise) if noise.active else None
        compiled = [t.name for t in (*config.extra_observations, *config.extra_rewards)
                    if t.compiled]  # fmt: skip
        if self._sensing is not None and compiled:
            raise ValueError(
                f"EnvConfig: the compiled hooks {compiled} read the simulator's true state, and "
                f"scenario {scenario.name!r} has sensor noise; give numpy terms instead "
                "(observation terms read the noisy view, reward terms the truth)"
            )
        self._follower_delay = sensing.DelayLine(
            scenario.actuation_delay, (batch_size, scenario.num_followers, 2)
        )
        self._learner_delay = sensing.DelayLine(
            self.config.action_delay, (batch_size, self.num_followers, 2)
        )
        self._base_full: np.ndarray | None = None  # the residual baseline's last action (B, F, 2)
        self.view: FormationView = self._look()
        every = self.learners.size == followers and (self.learners == np.arange(followers)).all()
        self._learner_slots = slice(1, None) if every else 1 + self.learners
        # Named bundles of the compiled post-step call, fixed with the scenario and the config
        # at construction (replace the FormationEpisodes to change them; .config is frozen).
        self._observation_options = measure.observation_options(
            robot, scenario.traction, self.config.slip_signals, self.config.true_mu,
            OBSERVATION_LIMIT,
        )  # fmt: skip
        self._limits = outcome.episode_limits(scenario)
        self._max_steps = scenario.max_steps
        self._reward = reward_module.reward_record(self.config.reward, self.config.team_reward)
        self._setup_scripted_step(batch_size)
        self._built = True

    def _setup_scripted_step(self, batch_size: int) -> None:
        """The fused route (baselines/fused_step.py): with compiled scripted laws, no compiled
        hook, no residual baseline and no action delay, the learners' commands, the physics,
        the outcome and the scripted laws of the next step are one compiled call; its laws'
        bundles are (re)built at every reset."""
        self._laws: tuple | None = None  # (LeaderLaw, TeammateLaw) once reset; None: plain
        scripted = [self.leader] + ([self.teammates] if self.teammates is not None else [])
        self._fusable = (
            self._fused is None
            and self.residual is None
            and self.config.action_delay == 0
            # the fused laws read the true measurement, act at once and read the step's own μ
            and self._sensing is None
            and self._estimator is None
            and self.scenario.actuation_delay == 0
            # the fused laws read μ from the step's own measurement, not the view's told μ
            and self.scenario.controller_model.mu_scale == 1.0
            and all(hasattr(policy, "fused_law") for policy in scripted)
        )
        if not self._fusable:
            return
        from baselines import fused_step  # lazy: the core never imports the controllers

        self._fused_step = fused_step
        self._commands_call = FixedTypes(fused_step.learner_commands)
        self._scripted_call = FixedTypes(fused_step.score_and_lead)
        followers = self.scenario.num_followers
        learning = set(self.learners.tolist())
        self._teammate_slots = np.array(
            [j for j in range(followers) if j not in learning], dtype=np.int64
        )
        self._next = np.zeros((batch_size, self.scenario.num_robots, 2))  # next commands
        self._every_row = np.ones(batch_size, dtype=bool)
        self._waiting: np.ndarray | None = None

    def _build_laws(self, mask: np.ndarray | None) -> None:
        """After a reset: the fused laws' bundles from the policies, and the scripted commands
        of the reset formations (all when ``mask`` is None or the route just started)."""
        view = self.view
        leader = self.leader.fused_law(view)
        teammates = self._fused_step.NO_TEAMMATE_LAW
        if self.teammates is not None:
            teammates = self.teammates.fused_law(view, self._teammate_slots)
        started = self._laws is not None
        self._laws = None if leader is None or teammates is None else (leader, teammates)
        if self._laws is None:
            return
        # itvsmc's formations that wait for the leader's first broadcast (see _tighten_teammates)
        self._waiting = teammates.pending if teammates.pending.size else None
        # (a writable copy of the mask: the compiled call's one type)
        rows = self._every_row if mask is None or not started else np.array(mask, dtype=bool)
        motion, errors = measurement_buffers(self.sim)  # writable, as the step's: one variant
        measure.measure(self.sim.arrays, motion, errors)  # the view's values
        self._fused_step.lead(
            *self._laws, motion, errors, view.parents, view.desired_distance,
            view.desired_bearing, self.sim.arrays.steps, rows, self._next,
        )  # fmt: skip

    _FIXED = frozenset(
        {"scenario", "config", "batch_size", "learners", "num_followers", "action_type",
         "action_scale", "fields", "observation_size", "reward_names", "sim", "leader",
         "teammates", "residual"}
    )  # fmt: skip

    def __setattr__(self, name: str, value: Any) -> None:
        """What the compiled step was built from cannot change afterwards: say so instead of
        silently running the old constants."""
        if name in self._FIXED and self.__dict__.get("_built"):
            raise AttributeError(
                f"FormationEpisodes.{name} is fixed when the environment is built (the compiled "
                f"step's constants follow from it); build a new environment with {name}=... "
                "instead"
            )
        super().__setattr__(name, value)

    def __getattr__(self, name: str) -> Any:
        """``view`` after a step, built on its first read from what the step left
        (``observe.view_parts``): a step whose view nobody reads (an RL face on the fused
        route) saves building it, ~1 µs of a 40 µs step at batch 1."""
        parts = self.__dict__.get("_view_parts") if name == "view" else None
        if parts is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        view = self.__dict__["view"] = snapshot_view(self.sim, parts)
        return view

    def _fuse_compiled_terms(self, batch: int, followers: int) -> tuple[Any, tuple, bool]:
        """The fused compiled step when a compiled hook is given (else None), the output
        buffers of the compiled hooks ((B, F, k) observation entries, (B, F) reward), and
        whether the fused step also appends them to the outputs (every extra term compiled)."""
        config = self.config
        compiled_obs = [t for t in config.extra_observations if t.compiled]
        compiled_rew = [t for t in config.extra_rewards if t.compiled]
        if len(compiled_obs) > 1 or len(compiled_rew) > 1:
            raise ValueError(
                "EnvConfig: at most one compiled ObservationTerm and one compiled RewardTerm "
                "(one compiled function may fill several entries)"
            )
        size = compiled_obs[0].size if compiled_obs else 0
        extra = (
            np.zeros((batch, followers, size)),
            np.zeros((batch, followers if compiled_rew else 0)),
        )
        if not (compiled_obs or compiled_rew):
            return None, extra, False
        every = len(compiled_obs) + len(compiled_rew)
        finish = every == len(config.extra_observations) + len(config.extra_rewards)
        fused = hooks.fused_step(
            compiled_obs[0].function if compiled_obs else None,
            compiled_rew[0].function if compiled_rew else None,
            finish,
        )
        return fused, extra, finish

    # --- observations ---------------------------------------------------------------------
    def _extra_observations(self, computed: bool) -> np.ndarray:
        """(B, F, k) the user's observation entries on the current view, in their order
        (``computed``: the compiled term's buffer is already filled for this view)."""
        terms, buffer = self.config.extra_observations, self._extra[0]
        blocks = hooks.on_view(terms, self.sim.arrays, self.view, buffer, computed)
        return np.concatenate(blocks, axis=-1)

    def _extra_rewards(self, terms: np.ndarray, rewards: np.ndarray, computed: bool):
        """The built-in terms (B, F_learn, 5) and rewards with the user's terms added."""
        extra_terms, buffer = self.config.extra_rewards, self._extra[1]
        view = self.view if self._sensing is None else self._truth  # rewards read the truth
        columns = hooks.on_view(extra_terms, self.sim.arrays, view, buffer, computed)
        extra = np.stack(columns, axis=-1)[:, self.learners]
        total = extra.sum(axis=-1)
        if self.config.team_reward:
            total = np.broadcast_to(total.mean(axis=1, keepdims=True), total.shape)
        return np.concatenate([terms, extra], axis=-1), rewards + total

    def _look(self, rows: np.ndarray | None = None) -> FormationView:
        """The view every policy reads: through the scenario's sensors when they are noisy
        (``rows``: the formations a partial reset just started)."""
        if self._sensing is not None:
            return self._sensing.view(rows=rows)
        return formation_view(self.sim)

    def _residual_base(self, reset_index: np.ndarray | None) -> np.ndarray:
        """The residual baseline's action (B, F, 2) on the current view. It acts once per
        view: after a partial reset the formations not reset keep their action of this instant
        (the baseline has already acted on it), and the reset ones get the action of a copy of
        the baseline, so that a stateful law (integrators, differences) is not advanced twice."""
        if reset_index is None or self._base_full is None:
            self._base_full = self.residual.act(self.view)
        else:
            copied = copy.deepcopy(self.residual)
            fresh = copied.act(self.view)
            merge_rows(self.residual, copied, reset_index, self.batch_size)
            self._base_full = self._base_full.copy()
            self._base_full[reset_index] = fresh[reset_index]
        return self._base_full

    def _measure(self, computed: bool = False, reset_index: np.ndarray | None = None):
        config = self.config
        residual_action = None
        if self.residual is not None:  # the baseline acts once per view; its action is observed
            base_action = self._residual_base(reset_index)
            self._base_action = base_action[:, self.learners]
            residual_action = base_action / self.action_scale
        obs = follower_observations(self.view, config.slip_signals, config.true_mu, residual_action)
        if self._estimator is not None:  # once per view, as the residual baseline
            if reset_index is None:
                estimates = self._estimator.update(self.view)
            else:
                estimates = self._estimator.update_rows(self.view, reset_index)
            obs = np.concatenate([obs, estimates[:, 1:, estimation.MU, None]], axis=-1)
        if config.extra_observations:
            obs = np.concatenate([obs, self._extra_observations(computed)], axis=-1)
        obs = obs[:, self.learners]
        if self.config.observation_noise > 0:
            obs = obs + self._noise.normal(0.0, self.config.observation_noise, obs.shape)
        return finite_observations(obs)

    def _push(self, obs: np.ndarray, reset_index: np.ndarray | None = None) -> np.ndarray:
        """Delay line: returns the observation ``observation_delay`` steps old; formations just
        reset see their reset observation until the line has filled. Without a delay it
        returns ``obs`` itself: after a partial reset the other formations' rows are then
        freshly measured (the faces read only the reset rows)."""
        if self.config.observation_delay == 0:
            return obs
        if reset_index is not None:
            self._history[:, reset_index] = obs[reset_index]
        else:
            self._history = np.roll(self._history, -1, axis=0)
            self._history[-1] = obs
        return self._history[0].copy()

    # --- episode control ------------------------------------------------------------------
    def reset(
        self,
        seed: int | None = None,
        mask: np.ndarray | None = None,
        simulator_seed: int | None = None,
        repeat: int | None = None,
    ) -> np.ndarray:
        """Reset all formations (or the masked ones); ``seed`` reseeds the scenario draws and
        the observation noise (independent streams). ``simulator_seed`` instead seeds the
        simulator's draws directly, as ``BatchSim(seed=simulator_seed)`` does (the evaluator's
        episodes: train.evaluate). ``repeat = E``: every block of E formations gets the same
        E episodes (:meth:`BatchSim.reset`); the observation noise, if any, is still drawn per
        formation."""
        if simulator_seed is not None:
            self.sim.reset(seed=simulator_seed, mask=mask, repeat=repeat)
            sensor_seed = sensing.sensor_seed(simulator_seed)
            estimator_seed = sensing.sensor_seed(simulator_seed).spawn(1)[0]
        elif seed is not None:
            sim_seed, noise_seed, sensor_seed, estimator_seed = np.random.SeedSequence(seed).spawn(
                4
            )
            self.sim.reset(seed=int(sim_seed.generate_state(1)[0]), mask=mask, repeat=repeat)
            self._noise = np.random.default_rng(noise_seed)
        else:
            self.sim.reset(mask=mask, repeat=repeat)
        if seed is not None or simulator_seed is not None:
            if self._sensing is not None:
                self._sensing.seed(sensor_seed)
            if self._estimator is not None:
                self._estimator.reseed(estimator_seed)
        index = np.arange(self.batch_size) if mask is None else np.flatnonzero(mask)
        self.view = self._look(rows=None if mask is None else index)
        if self._estimator is not None:
            self._estimator.reset(self.view, mask)
        self.leader.reset(self.view, mask)
        for policy in (self.teammates, self.residual):
            if policy is not None:
                policy.reset(self.view, mask)
        if self._fusable:
            self._build_laws(mask)
        self._learner_delay.reset(mask)
        self._follower_delay.reset(mask)
        measured = self._measure(reset_index=None if mask is None else index)
        return self._push(measured, reset_index=index)

    def reset_info(self) -> dict[str, Any]:
        """The batched info of the current (just reset) view, with the keys of a step's info:
        d_P, the learners' errors, zero reward terms, termination code 0, the time — so that
        libraries that spec infos from ``reset`` (TorchRL) see every key a step reports."""
        view = self.view if self._sensing is None else formation_view(self.sim)  # the truth
        learners = self.learners
        terms = np.zeros((self.batch_size, self.num_followers, len(self.reward_names)))
        return {
            "procrustes": self.sim.shape_distortion(),
            "distance_error": (view.distance - view.desired_distance)[:, learners],
            "bearing_error": wrap_angle(view.bearing - view.desired_bearing)[:, learners],
            "reward_terms": reward_module.RewardTerms(terms, self.reward_names),
            "termination": np.zeros(self.batch_size, dtype=np.int64),
            "time": self.sim.time,
        }

    def check_actions(self, actions: np.ndarray, names: list[str] | None = None) -> np.ndarray:
        """(B, F, 2) float actions; NaN/inf raise ``ValueError`` naming the agent, values that
        are not real numbers ``ActionTypeError``."""
        actions = real_actions(actions, "the followers")  # the faces name the agent first
        if not actions.flags.c_contiguous:  # the compiled post-step call is typed for C order
            actions = np.ascontiguousarray(actions)
        expected = (self.batch_size, self.num_followers, 2)
        if actions.shape != expected:
            raise ValueError(f"actions shape {actions.shape} != {expected}")
        if np.isfinite(actions).all():
            return actions
        bad = ~np.isfinite(actions).all(axis=-1)
        if bad.any():
            b, j = np.argwhere(bad)[0]
            who = names[j] if names is not None else f"follower_{j}"
            raise ValueError(
                f"non-finite action for {who} (formation {b}): {actions[b, j].tolist()}"
            )
        return actions

    def step(self, actions: np.ndarray, names: list[str] | None = None) -> StepResult:
        """Advance every formation one control step. ``actions`` (B, F, 2) normalised to
        [−1, 1] (finite values beyond are clipped); NaN/inf raise before any state changes,
        naming the agent (``names``: the agents' names, by follower)."""
        if self._laws is not None:  # the fused route: one compiled call (_setup_scripted_step)
            return self._fused_step_of(actions, names)
        actions = _clipped(self.check_actions(actions, names))
        full = np.empty((self.batch_size, self.scenario.num_robots, 2))
        full[:, :1] = self.leader.act(self.view)
        if self.teammates is not None:
            full[:, 1:] = self.teammates.act(self.view)
        full[:, self._learner_slots] = self._learner_delay.push(self._commands_of(actions))
        full[:, 1:] = self._follower_delay.push(full[:, 1:])
        self.sim.step(full)
        return self._observe_and_score(actions)

    def _commands_of(self, actions: np.ndarray) -> np.ndarray:
        """Physical commands (B, F_learn, 2) of normalised actions (+ the residual baseline)."""
        if self.residual is None:
            return actions * self.action_scale
        return self.config.residual_scale * actions * self.action_scale + self._base_action

    def _fused_step_of(self, actions: Any, names: list[str] | None) -> StepResult:
        """:meth:`step` in three compiled calls (``baselines.fused_step``): the learners'
        commands, the physics, the outcome with the scripted laws of the next step; then the
        observations (noise, delay) and the info as in the plain route."""
        raw = real_actions(actions, "the followers")  # float64
        expected = (self.batch_size, self.num_followers, 2)
        if raw.shape != expected:
            raise ValueError(f"actions shape {raw.shape} != {expected}")
        if not (raw.flags.c_contiguous and raw.flags.writeable):  # the call's fixed type
            raw = np.array(raw, dtype=float, order="C")
        sim, config = self.sim, self.config
        motion, errors = measurement_buffers(sim)
        fast = config.observation_noise == 0
        out = outcome.outputs(self.batch_size, self.num_followers, self._base_size if fast else 0,
                              len(reward_module.REWARD_TERMS))  # fmt: skip
        clipped, flags = np.empty(expected), np.empty((2, self.batch_size), dtype=bool)
        if not self._commands_call(raw, self.learners, self.action_scale, clipped, self._next):
            self.check_actions(raw, names)  # a learner's non-finite action: named
            b, r = np.argwhere(~np.isfinite(self._next).all(axis=-1))[0]
            raise ValueError(
                f"non-finite command of the scripted {'leader' if r == 0 else 'teammate'} "
                f"(formation {b}, robot {r}): {self._next[b, r].tolist()}"
            )
        sim.advance(self._next)
        self._scripted_call(
            sim.arrays, motion, errors, self._observation_options, fast, self.learners,
            clipped, self._limits, self._reward, out, *self._laws, self._every_row,
            self._max_steps, self._next, flags,
        )  # fmt: skip
        if self._waiting is not None and self._waiting.any():
            self._tighten_teammates(measured_view(sim, motion, errors))
        return self._result(out, motion, errors, flags[0], flags[1], fast)

    def _tighten_teammates(self, view: FormationView) -> None:
        """``itvsmc`` teammates (``initial_leader="first_command"``): the formations whose
        leader's first command is in this step's broadcast (``view``) have their design
        tightened in Python (``ITVSMC.tighten_first``, as its ``act`` does), then their
        commands of the next step computed (``fused_step.teammates_only``; the compiled call
        left them out). This happens even when the step ends their episode; the reset that
        follows designs them afresh."""
        first = self.teammates.tighten_first(view)
        if first.size == 0:
            return
        rows = np.zeros(self.batch_size, dtype=bool)
        rows[first] = True
        self._fused_step.teammates_only(  # writable copies: the types the compiled step uses
            self._laws[1], view.motion.copy(), view.errors.copy(), view.parents,
            view.desired_distance, view.desired_bearing, self.sim.arrays.steps, rows, self._next,
        )  # fmt: skip

    def _observe_and_score(self, actions: np.ndarray) -> StepResult:
        """The new view, the observations and the outcome of the step just taken: one compiled
        call (``outcome.observe_and_score``); with a residual baseline or observation noise
        the observations are then built from the view (``_measure``)."""
        sim, config = self.sim, self.config
        motion, errors = measurement_buffers(sim)
        fast = self.residual is None and config.observation_noise == 0 and self._sensing is None
        fast = fast and self._estimator is None
        size, terms = self._base_size if fast else 0, len(reward_module.REWARD_TERMS)
        if self._finish:  # the fused step appends the user's entries and terms itself
            size, terms = self.observation_size if fast else 0, len(self.reward_names)
        out = outcome.outputs(self.batch_size, self.num_followers, size, terms)
        bundles = (self._observation_options, fast, self.learners, actions, self._limits)
        if self._fused is None:
            self._step_call(sim.arrays, motion, errors, *bundles, self._reward, out)
        else:
            self._step_call(sim.arrays, motion, errors, *bundles, self._reward, out, self._extra)
        terminated, truncated = out.code > 0, sim.steps >= self._max_steps
        return self._result(out, motion, errors, terminated, truncated, fast)

    def _result(self, out: Any, motion: np.ndarray, errors: np.ndarray, terminated: np.ndarray,
                truncated: np.ndarray, fast: bool) -> StepResult:  # fmt: skip
        """The StepResult of the compiled call's outputs: the step's view, the observations
        (from the view when not ``fast``, with the user's entries), the info."""
        sim, config = self.sim, self.config
        observations, procrustes, distance_error, bearing_error, code, terms, rewards = out
        # (dict stores: the hot path skips the fixed-attribute guard; ``view`` is not fixed)
        if self._sensing is None:  # the view is built when first read (__getattr__)
            self.__dict__.pop("view", None)
            self.__dict__["_view_parts"] = view_parts(sim, motion, errors)
        else:  # what the robots' sensors read of the step just taken
            self.__dict__["view"] = self._sensing.view(motion)
            self._truth = measured_view(sim, motion, errors)  # what the reward terms read
        fused = self._fused is not None
        if not fast:
            observations = self._measure(computed=fused)
        elif config.extra_observations and not self._finish:
            extra = self._extra_observations(computed=fused)[:, self.learners]
            observations = np.concatenate([observations, finite_observations(extra)], axis=-1)
        observations = self._push(observations)
        if config.extra_rewards and not self._finish:
            terms, rewards = self._extra_rewards(terms, rewards, computed=fused)
        info = {
            "procrustes": procrustes,
            "distance_error": distance_error,
            "bearing_error": bearing_error,
            "reward_terms": reward_module.RewardTerms(terms, self.reward_names),
            "termination": code,  # (B,) int codes: outcome.TERMINATION_NAMES[code]
            "time": sim.time,
        }
        return StepResult(observations, rewards, terminated, truncated, info)
