"""PettingZoo faces: ``parallel_env`` (ParallelEnv), ``env`` (AEC) and ``raw_env``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from pettingzoo import ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from formation_env.episode import (
    REAL_KINDS,
    ActionTypeError,
    FormationEpisodes,
    follower_infos,
    real_actions,
    resolve,
)
from formation_env.face_order import warn_step_after_end
from formation_env.face_render import FaceRendering
from formation_env.scenario import Scenario


class FormationParallelEnv(ParallelEnv):
    """Leader-follower formation control of wheeled robots, one agent per follower.

    ## Description
    A scripted leader (robot 0, a baseline named by the scenario's ``leader_policy``) follows a
    path; each follower ``follower_j`` (robot j + 1) keeps its distance l and bearing ψ to its
    direct leader at (l_d, ψ_d) (docs/environment.md). Plants: kinematic unicycle, dynamic
    without slip, dynamic with Pacejka wheel slip (the scenario's ``plant``). One environment
    step is one control step of the scenario (its ``sim.control_dt``; physics substeps
    inside).

    ## Action Space
    ``Box(-1, 1, (2,), float32)`` per agent. ``action_type="torque"``: (τ_right, τ_left) / τ_max;
    ``"unicycle"``: (v / v_max, ω / ω_max), tracked by the inner wheel-speed PI loop on the
    dynamic plants (the kinematic plant takes only "unicycle"). Finite values outside [−1, 1]
    are clipped; NaN/inf raise ``ValueError`` naming the agent, before any state changes;
    strings, complex numbers and objects raise ``ActionTypeError`` (a ``TypeError``), and so
    does anything but a dict agent name → action.

    ## Observation Space
    ``Box(-1e6, 1e6, (n,), float32)`` per agent, in the follower's own frame
    (declared once in ``formation_env.observation_spec``; this table is checked against it):

    | index | name | meaning | unit |
    |---|---|---|---|
    | 0 | ``distance_error`` | e_l = l − l_d | m |
    | 1 | ``bearing_error`` | e_ψ = wrap(ψ − ψ_d) | rad |
    | 2 | ``distance_rate`` | l̇ | m/s |
    | 3 | ``bearing_rate`` | ψ̇ | rad/s |
    | 4 | ``sin_relative_heading`` | sin γ (γ = θ_K + ψ − θ_j) | — |
    | 5 | ``cos_relative_heading`` | cos γ | — |
    | 6 | ``forward_speed`` | own forward speed v0 | m/s |
    | 7 | ``turn_rate`` | own turn rate φ̇ | rad/s |
    | 8 | ``lateral_velocity`` | own lateral velocity η̇ at P0 (0 without slip) | m/s |
    | 9 | ``wheel_speed_right`` | right wheel speed ω1 (0 if kinematic) | rad/s |
    | 10 | ``wheel_speed_left`` | left wheel speed ω2 (0 if kinematic) | rad/s |
    | 11 | ``leader_speed`` | direct leader's v0 (broadcast) | m/s |
    | 12 | ``leader_turn_rate`` | direct leader's φ̇ (broadcast) | rad/s |
    | 13 | ``leader_acceleration_x`` | leader's look-ahead acceleration, own x | m/s² |
    | 14 | ``leader_acceleration_y`` | leader's look-ahead acceleration, own y | m/s² |
    | 15 | ``leader_turn_acceleration`` | direct leader's φ̈ (broadcast) | rad/s² |
    | 16 | ``distance`` | l to the direct leader (with e_l: l_d) | m |
    | 17 | ``sin_bearing`` | sin ψ (the l-ψ rates depend on ψ itself) | — |
    | 18 | ``cos_bearing`` | cos ψ | — |
    | 19 | ``slip_ratio_right`` | [``slip_signals``] slip ratio sr1, right (0 if no slip) | — |
    | 20 | ``slip_ratio_left`` | [``slip_signals``] slip ratio sr2, left | — |
    | 21 | ``slip_angle`` | [``slip_signals``] slip angle sa | rad |
    | 22 | ``true_mu`` | [``true_mu``] μ under the robot (exact: privileged) | — |
    | 23 | ``residual_action_0`` | [``residual``] residual baseline: τ_R/τ_max or v/v_max | — |
    | 24 | ``residual_action_1`` | [``residual``] residual baseline: τ_L/τ_max or ω/ω_max | — |
    | 25 | ``estimated_mu`` | [``estimated_mu``] μ̂, the robot's online estimate | — |

    The entries of an option that is off are absent (later blocks move up); the user's
    ``extra_observations`` (formation_env.hooks) come last. ``observation_noise`` adds seeded
    Gaussian noise, ``observation_delay`` delays by whole control steps. Observations are
    always finite (clipped to ±1e6).

    ## Rewards
    Per follower j and step: −w_p·d_P − w_l·|e_l| − w_ψ·|e_ψ| − w_u·‖u‖² with d_P the formation's
    size-and-shape Procrustes distance (m) and u the normalised action; defaults
    w_p = 1, w_l = 0.5, w_ψ = 0.5, w_u = 0.01 (``reward=RewardWeights(...)``);
    ``team_reward=True`` gives every follower the mean. ``info["reward_<term>"]`` has each term,
    including ``termination``: on a terminating step −w_p·D·(steps left), D the broken-formation
    distance (10 m when off), so that ending an episode early never pays
    (``RewardWeights.termination`` scales it; 0 switches it off).

    ## Starting State
    The scenario's initial poses (randomised per reset for a scenario with ``randomization``).

    ## Episode End
    Truncation after the scenario's ``max_steps``. Termination (all agents) when the formation
    is broken (d_P above ``formation_broken_distance``, default 10 m), on collision (robot discs
    of ``collision_radius`` overlap), or on numerical divergence; ``info["termination"]`` says
    which as an int code — 0 none, 1 diverged, 2 collision, 3 formation_broken
    (``formation_env.TERMINATION_NAMES[code]``): infos hold numbers only, so TorchRL and RLlib
    can spec them. After the end, ``step`` simulates nothing: it warns once per episode and
    returns five empty dicts (no agent is alive), as PettingZoo's order enforcing warns for
    the AEC env (formation_env/face_order.py); ``step`` before the first
    ``reset`` raises ``ResetNeeded``. The AEC ``env`` checks each agent's action on its own
    turn (a NaN is refused there, nothing changed).

    ## Arguments
    ``parallel_env(scenario="paper_b_mu03", render_mode=None, **overrides)``: a preset name, a
    .yaml/.json file or a ``Scenario``; overrides are Scenario fields (e.g. ``episode_length``,
    ``formation_broken_distance``, ``sim``), ``max_cycles`` (the episode length in env steps,
    PettingZoo's name, applied after every other override) or ``EnvConfig`` fields
    (formation_env.episode.EnvConfig):

    - ``action_type``: "torque" or "unicycle" (default: "torque", "unicycle" if kinematic);
    - ``reward``: ``RewardWeights`` (or a dict of its fields); ``team_reward``: bool;
    - ``slip_signals``, ``true_mu`` (the true μ: privileged), ``estimated_mu`` (each follower's
      online estimate, formation_env.estimation; the slip plant): bool, the optional
      observation blocks (``mu_estimate``, the old name of ``true_mu``, still works, with a
      FutureWarning);
    - ``observation_noise`` (std, ≥ 0), ``observation_delay`` (control steps, 0–1000);
    - ``action_delay``: control steps (0–1000) before the learners' commands act (the
      scenario's ``actuation_delay`` and ``sensor_noise`` are met by every follower, scripted or
      learning: formation_env.sensor_noise);
    - ``leader_policy``: a leader baseline's name (default: the scenario's);
    - ``residual``: a follower baseline's name, the learner's action is added to its action;
      ``residual_scale`` in (0, 1] scales the learner's part;
    - ``extra_observations``, ``extra_rewards``: the user's ``ObservationTerm`` and
      ``RewardTerm`` hooks (formation_env.hooks).

    Unknown names raise ``UnknownOptionError`` (a ``TypeError`` and a ``ValueError``) listing
    the valid ones. The options are fixed at construction: setting ``env.episodes.config``
    (or ``set_attr`` on the VecEnv) raises ``AttributeError``; build a new env instead.

    ## Version History
    - v0: initial version. Since 0.2: ``info["termination"]`` is an int code (it was a name or
      None); unknown options raise ``UnknownOptionError`` (a TypeError and a ValueError).
    """

    metadata = {
        "name": "formation_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 25,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | Scenario = "paper_b_mu03",
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        self.scenario, config = resolve(scenario, overrides)
        self.render_mode = render_mode
        self.episodes = FormationEpisodes(self.scenario, 1, config)
        self.possible_agents = [f"follower_{j}" for j in range(self.scenario.num_followers)]
        self._agent_set = frozenset(self.possible_agents)
        self.agents: list[str] = []
        self._episode: int | None = None  # None: never reset; the warned-after-end episode below
        self._warned_episode: int | None = None
        self._rendering = FaceRendering(self.scenario, render_mode)
        n = self.episodes.observation_size
        self._observation_space = spaces.Box(-1e6, 1e6, (n,), np.float32)
        self._action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        sim = self.episodes.sim
        # finite: the simulator freezes a formation beyond its divergence limits (1e5 m, 1e4 m/s)
        self._state_space = spaces.Box(
            -1e9, 1e9, (int(np.prod(sim.state.shape[1:])),), dtype=np.float32
        )

    def observation_space(self, agent: str) -> spaces.Box:
        """The same space object every call (built once; not a functools.cache on the method,
        whose class-level cache would keep every env alive)."""
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._action_space

    @property
    def state_space(self) -> spaces.Box:
        return self._state_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; agents: {self.possible_agents}")

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        observations = self.episodes.reset(seed=seed)[0]
        self.agents = list(self.possible_agents)
        self._episode = 0 if self._episode is None else self._episode + 1
        self._rendering.reset()
        infos = dict(zip(self.agents, follower_infos(self.episodes.reset_info()), strict=True))
        return {a: observations[j] for j, a in enumerate(self.agents)}, infos

    def step(self, actions: dict[str, np.ndarray]):
        if type(actions) is not dict and not isinstance(actions, Mapping):
            raise ActionTypeError(
                f"actions must be a dict agent name → (2,) array; got {type(actions).__name__}"
            )
        if not self.agents:
            return self._step_without_agents()
        if actions.keys() != self._agent_set:
            unknown = sorted(set(actions) - self._agent_set)
            if unknown:
                raise ValueError(f"actions for unknown or finished agent(s) {unknown}")
            missing = sorted(self._agent_set - set(actions))
            raise ValueError(f"missing actions for agent(s) {missing}")
        try:
            batch = np.array([[actions[a] for a in self.possible_agents]])
        except (TypeError, ValueError):  # ragged or not numbers: named below
            batch = None
        if (
            batch is None
            or batch.dtype.kind not in REAL_KINDS
            or batch.shape != (1, len(self.possible_agents), 2)
        ):
            for agent in self.possible_agents:
                self.check_action(agent, actions[agent])
            raise ValueError(f"actions {actions!r} are not one (2,) array per agent")
        result = self.episodes.step(batch, self.possible_agents)
        terminated, truncated = bool(result.terminated[0]), bool(result.truncated[0])
        agents = self.agents
        observations = result.observations[0]
        obs = dict(zip(agents, observations, strict=True))
        rewards = dict(zip(agents, result.rewards[0].tolist(), strict=True))
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated and not terminated)
        infos = dict(zip(agents, follower_infos(result.info), strict=True))
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def check_action(self, agent: str, action: Any) -> np.ndarray:
        """``agent``'s action as a (2,) float array, or ``ActionTypeError`` (not real numbers)
        / ``ValueError`` (wrong shape, NaN or inf) naming the agent; changes nothing."""
        try:
            checked = real_actions(action, agent)
        except (TypeError, ValueError) as error:
            raise ActionTypeError(f"action of {agent} is not numeric: {error}") from None
        if checked.shape != (2,):
            raise ValueError(f"action of {agent} has shape {checked.shape}; expected (2,)")
        if not np.isfinite(checked).all():
            raise ValueError(f"non-finite action for {agent}: {checked.tolist()}")
        return checked

    def _step_without_agents(self):
        if self._episode is None:
            raise ResetNeeded("reset() needs to be called before step()")
        if self._warned_episode != self._episode:
            self._warned_episode = self._episode
            warn_step_after_end("every agent is terminated or truncated", "five empty dicts")
        return {}, {}, {}, {}, {}

    def state(self) -> np.ndarray:
        """The global state: every robot's plant state, leader first, flattened (SI units)."""
        return self.episodes.sim.state[0].reshape(-1).astype(np.float32)

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """A frame per ``render_mode``. ``mode`` (optional, positional) must equal the env's
        ``render_mode`` when given: wrappers such as RLlib's ``ParallelPettingZooEnv`` pass
        it; to switch modes, build the env with another ``render_mode``."""
        if mode is not None and mode != self.render_mode:
            raise ValueError(
                f"render({mode!r}): this env was built with render_mode={self.render_mode!r}"
            )
        return self._rendering.render(self.episodes.sim)

    def close(self) -> None:
        self._rendering.close()


def parallel_env(scenario: str | Scenario = "paper_b_mu03", **kwargs: Any) -> FormationParallelEnv:
    """The PettingZoo ParallelEnv (see :class:`FormationParallelEnv`)."""
    return FormationParallelEnv(scenario, **kwargs)


class FormationAECEnv(parallel_to_aec_wrapper):
    """PettingZoo's AEC view of :class:`FormationParallelEnv` that checks each agent's action
    on its own turn: a bad action raises there (naming the agent) and changes nothing, instead
    of being stored and failing on the last agent's turn — which left the env stuck."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        live = not (self.terminations.get(agent) or self.truncations.get(agent))
        if live and action is not None:
            action = self.env.check_action(agent, action)
        super().step(action)


def raw_env(scenario: str | Scenario = "paper_b_mu03", **kwargs: Any) -> FormationAECEnv:
    """The AEC version, unwrapped (PettingZoo habit)."""
    return FormationAECEnv(parallel_env(scenario, **kwargs))


def env(scenario: str | Scenario = "paper_b_mu03", **kwargs: Any):
    """The AEC version with PettingZoo's order enforcing."""
    return wrappers.OrderEnforcingWrapper(raw_env(scenario, **kwargs))
