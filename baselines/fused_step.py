"""The env's control step with no Python between its compiled calls when the scripted laws are
compiled: the learners' commands (:func:`learner_commands`), the physics kernel
(``BatchSim.advance``), then ONE call for the measurement, observations and outcome
(:func:`formation_env.outcome.observe_and_score`) and the scripted leader's and teammates'
laws on the new measurement, which give the commands of the NEXT step (:func:`score_and_lead`;
docs/environment.md, "One control step, and what it costs"). The kernel is called on its own
(not linked into these functions): linking its machine code into another compiled function
re-optimises all of it, ~35 s more of first compile.

Laws that can run here (``Policy.fused_law``): the leaders ``leader_io``, ``leader_slip`` and
``kanayama`` on every family of built-in paths (their compiled frame, ``paths/frame.py``, and
reference, ``paths/reference_compiled.py``), the teammates ``lpsi_io``, ``lpsi_slip``,
``lpsi_kinematic``, ``smc`` and ``itvsmc`` (whose default tightens its design in Python on
the leader's first broadcast after a reset: the compiled call leaves those formations to the
env, which tightens them and calls :func:`teammates_only`). Each law's bundle holds its
constants and its state (the leader's active segment; the slip-sensitive law's previous
broadcast and sliding state; the sliding-mode laws' parameters and integral) as the policy's own
arrays, so the policy stays what its ``act`` would have left; formations outside ``rows`` keep
their state. The same compiled functions as the policies' ``act`` (path frame,
``_io_torques``, ``leader_compiled.slip_torques``, the path reference and
``kanayama._tracking_commands``,
``lpsi_compiled.io_torques``, ``slip_torques`` and ``kinematic_commands``,
``sliding_mode_compiled.sliding_mode_step``) compute the commands: the fused and the plain
steps agree bitwise (tests/test_fused_step.py); the laws' diagnostics (``kanayama``'s last error
and command, the sliding-mode laws' ``last_internals``) are written in place, for the command
of the next step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from baselines.kanayama import _tracking_commands
from baselines.leader import _io_torques
from baselines.leader_compiled import slip_torques
from baselines.lpsi_compiled import io_torques, kinematic_commands
from baselines.lpsi_compiled import slip_torques as follower_slip_torques
from baselines.sliding_mode_compiled import sliding_mode_step
from formation_env.measure import LOOK_AHEAD
from formation_env.outcome import observe_and_score
from formation_env.paths.frame import _frame
from formation_env.paths.reference_compiled import references

LEADER_IO, LEADER_SLIP, KANAYAMA = 0, 1, 2
NO_TEAMMATES, LPSI_IO, LPSI_SLIP, LPSI_KINEMATIC, SLIDING_MODE = 0, 1, 2, 3, 4


class LeaderLaw(NamedTuple):
    """The scripted leader's law for the fused step (``LeaderIO/LeaderSlip/Kanayama
    .fused_law``)."""

    kind: int  # LEADER_IO, LEADER_SLIP or KANAYAMA
    frame: tuple  # the family's paths.frame.FrameArrays
    segment: np.ndarray  # (B,) int64, the policy's active segments (advanced in place)
    path_index: np.ndarray  # (B,) the simulator's path_index (replaced at reset: rebuild)
    desired_speed: np.ndarray  # (B,) the simulator's leader_speed (replaced at reset)
    model: np.ndarray  # (8,) models.model_row
    traction: np.ndarray  # (4,) models.traction_row
    gains: np.ndarray  # leader_io (k_p, k_v, k_s, min_alignment); leader_slip (k_p, k_v,
    # k_i, k_0, k_1, traction_damping, min_alignment); kanayama (k_x, k_y, k_θ, v_min, v_max,
    # ω_max, offset, control_dt)
    # kanayama only (empty otherwise): the policy's last_error (B, 3) and last_command (B, 2)
    error: np.ndarray = np.zeros((0, 3))
    unclipped: np.ndarray = np.zeros((0, 2))


class TeammateLaw(NamedTuple):
    """The scripted teammates' law for the fused step (``LPsiIO/LPsiSlip/LPsiKinematic/SMC/
    ITVSMC.fused_law``)."""

    kind: int  # NO_TEAMMATES, LPSI_IO, LPSI_SLIP, LPSI_KINEMATIC or SLIDING_MODE
    slots: np.ndarray  # (k,) int64 indices of the scripted followers (0-based)
    model: np.ndarray  # (8,) models.model_row
    gains: np.ndarray  # lpsi_io and lpsi_kinematic (k_p, k_v, min_distance); lpsi_slip (k_p,
    # k_v, k_i, traction_damping, min_distance, control_dt, jerk_alpha); smc and itvsmc
    # (offset, control_dt, speed bound, turn-rate bound)
    # lpsi_slip only (empty otherwise): models.traction_row, the policy's previous broadcast
    # (B, R, 2) and (B, R), its outer loop's switching gains (4,) and sliding state (B, F, 5)
    traction: np.ndarray = np.zeros(4)
    previous_acc: np.ndarray = np.zeros((0, 0, 2))
    previous_turn: np.ndarray = np.zeros((0, 0))
    switching: np.ndarray = np.zeros(4)
    sliding: np.ndarray = np.zeros((0, 0, 5))
    # smc and itvsmc only: the policy's surface parameters (6, B, F, 2) in PARAMETER_NAMES
    # order (A, B, C, t_f, K, Φ), its integral ∫e (B, F, 2, advanced in place), the times of
    # its formations' resets (B,) and, itvsmc with initial_leader="first_command" only, its
    # formations waiting for the leader's first broadcast (B,): once it has arrived (time >
    # start) the law leaves them to the env (:func:`teammates_only`, after the tightening)
    surface: np.ndarray = np.zeros((6, 0, 0, 2))
    integral: np.ndarray = np.zeros((0, 0, 2))
    start: np.ndarray = np.zeros(0)
    pending: np.ndarray = np.zeros(0, dtype=np.bool_)
    # smc and itvsmc: the policy's last_internals, written for the formations acted on: the
    # times since reset (B,) and (error, surface, command, clipped) (4, B, F, 2)
    internal_time: np.ndarray = np.zeros(0)
    internals: np.ndarray = np.zeros((4, 0, 0, 2))


NO_TEAMMATE_LAW = TeammateLaw(NO_TEAMMATES, np.zeros(0, np.int64), np.zeros(8), np.zeros(3))


@njit(cache=True)
def lead(leader, teammates, motion, errors, parents, desired_distance, desired_bearing, steps,
         rows, commands):  # fmt: skip
    """The scripted laws on a measurement, for the formations where ``rows`` (B,) is True:
    the leader's command into ``commands[:, 0]`` (its segment advanced), the teammates' into
    their robots' slots; other rows keep their commands and segments."""
    if leader.kind == KANAYAMA:
        _track(leader, motion, steps, rows, commands)
    else:
        _follow_path(leader, motion, rows, commands)
    teammates_only(teammates, motion, errors, parents, desired_distance, desired_bearing, steps,
                   rows, commands)  # fmt: skip


@njit(cache=True)
def teammates_only(teammates, motion, errors, parents, desired_distance, desired_bearing, steps,
                   rows, commands):  # fmt: skip
    """The teammates' part of :func:`lead`: their commands into their robots' slots and their
    state advanced, for the formations ``rows``."""
    batch = motion.shape[0]
    if teammates.kind == NO_TEAMMATES:
        return
    t = teammates.gains
    if teammates.kind == LPSI_IO:
        follower = io_torques(motion, errors, parents, desired_distance, desired_bearing,
                              teammates.model, t[0], t[1], t[2])  # fmt: skip
    elif teammates.kind == LPSI_KINEMATIC:
        follower = kinematic_commands(motion, errors, parents, desired_distance,
                                      desired_bearing, t[2], t[0], t[1])  # fmt: skip
    elif teammates.kind == SLIDING_MODE:
        rows = _sliding_rows(teammates, steps, rows)
        follower = _sliding_teammates(teammates, motion, errors, parents, desired_distance,
                                      desired_bearing, steps, rows)  # fmt: skip
    else:
        follower = _slip_teammates(teammates, motion, errors, parents, desired_distance,
                                   desired_bearing, rows)  # fmt: skip
    for b in range(batch):
        if rows[b]:
            for j in teammates.slots:
                commands[b, 1 + j, 0] = follower[b, j, 0]
                commands[b, 1 + j, 1] = follower[b, j, 1]


@njit(cache=True)
def _follow_path(leader, motion, rows, commands):
    """A path-following leader's torques (``leader_io``, ``leader_slip``) on its path frame."""
    batch = motion.shape[0]
    points = np.empty((batch, 2))
    for b in range(batch):
        points[b, 0], points[b, 1] = motion[b, 0, LOOK_AHEAD], motion[b, 0, LOOK_AHEAD + 1]
    segment = leader.segment.copy()
    lateral, heading, curvature = np.empty(batch), np.empty(batch), np.empty(batch)
    _frame(points, leader.path_index, segment, lateral, heading, curvature, leader.frame)
    g = leader.gains
    if leader.kind == LEADER_IO:
        torque = _io_torques(motion, lateral, heading, curvature, leader.desired_speed,
                             leader.model, g[0], g[1], g[2], g[3])  # fmt: skip
    else:
        torque = slip_torques(motion, lateral, heading, curvature, leader.desired_speed,
                              leader.model, leader.traction, g[0:3], g[3:5], g[5],
                              g[6])  # fmt: skip
    for b in range(batch):
        if rows[b]:
            leader.segment[b] = segment[b]
            commands[b, 0, 0], commands[b, 0, 1] = torque[b, 0], torque[b, 1]


@njit(cache=True)
def _track(leader, motion, steps, rows, commands):
    """``kanayama``'s (v, ω) on its paths' time reference at each formation's time
    (steps × control_dt, as the simulator counts it); its last_error and last_command
    written for ``rows``."""
    batch = motion.shape[0]
    g = leader.gains
    times = np.empty(batch)
    for b in range(batch):
        times[b] = steps[b] * g[7]
    reference = np.empty((batch, 5))
    references(times, leader.path_index, leader.frame, reference)
    error, unclipped, command = np.empty((batch, 3)), np.empty((batch, 2)), np.empty((batch, 1, 2))
    _tracking_commands(motion, reference, (g[0], g[1], g[2]), g[6], (g[3], g[4], g[5]), error,
                       unclipped, command)  # fmt: skip
    for b in range(batch):
        if rows[b]:
            leader.error[b] = error[b]
            leader.unclipped[b] = unclipped[b]
            commands[b, 0, 0], commands[b, 0, 1] = command[b, 0, 0], command[b, 0, 1]


@njit(cache=True)
def _slip_teammates(teammates, motion, errors, parents, desired_distance, desired_bearing,
                    rows):  # fmt: skip
    """``lpsi_slip``'s torques (B, F, 2); its state advances in the formations ``rows`` only."""
    t = teammates.gains
    acc, turn, sliding = teammates.previous_acc, teammates.previous_turn, teammates.sliding
    every = True
    for b in range(rows.size):
        every = every and rows[b]
    kept_acc, kept_turn, kept_sliding = acc, turn, sliding
    if not every:
        kept_acc, kept_turn, kept_sliding = acc.copy(), turn.copy(), sliding.copy()
    follower = follower_slip_torques(
        motion, errors, parents, desired_distance, desired_bearing, teammates.model,
        teammates.traction, t[0:3], t[3], t[4], t[5], acc, turn, teammates.switching, sliding,
        t[6],
    )  # fmt: skip
    if not every:
        for b in range(rows.size):
            if not rows[b]:
                acc[b], turn[b], sliding[b] = kept_acc[b], kept_turn[b], kept_sliding[b]
    return follower


@njit(cache=True)
def _sliding_rows(teammates, steps, rows):
    """``rows`` without the formations whose ``itvsmc`` design waits for the leader's first
    broadcast and has it now (time > reset time): the env tightens those, then acts on them
    (``FormationEpisodes._tighten_teammates``); ``rows`` itself when there are none."""
    pending, start, control_dt = teammates.pending, teammates.start, teammates.gains[1]
    if pending.size == 0:
        return rows
    kept = np.empty(rows.size, dtype=np.bool_)  # a new array: ``rows`` may be shared or read-only
    for b in range(rows.size):
        kept[b] = rows[b] and not (pending[b] and steps[b] * control_dt - start[b] > 0.0)
    return kept


@njit(cache=True)
def _sliding_teammates(teammates, motion, errors, parents, desired_distance, desired_bearing,
                       steps, rows):  # fmt: skip
    """``smc``'s or ``itvsmc``'s clipped (v, ω) (B, F, 2) at each formation's time since its
    reset (steps × control_dt, as the simulator counts it, minus the reset's time); the
    integral advances in the formations ``rows`` only."""
    t, integral, p = teammates.gains, teammates.integral, teammates.surface
    batch, followers = errors.shape[0], errors.shape[1]
    elapsed = np.empty(batch)
    every = True
    for b in range(batch):
        elapsed[b] = steps[b] * t[1] - teammates.start[b]
        every = every and rows[b]
    kept = integral if every else integral.copy()
    found = np.empty((4, batch, followers, 2))  # error, surface, command, clipped
    sliding_mode_step(motion, errors, parents, desired_distance, desired_bearing, t[0], elapsed,
                      t[1], p[0], p[1], p[2], p[3], p[4], p[5], integral, t[2:4], found[0],
                      found[1], found[2], found[3])  # fmt: skip
    internals = teammates.internals
    for b in range(batch):
        if not rows[b]:
            integral[b] = kept[b]
        elif internals.shape[1] == batch:
            teammates.internal_time[b] = elapsed[b]
            for k in range(4):
                internals[k, b] = found[k, b]
    return found[3]


@njit(cache=True)
def learner_commands(raw_actions, learners, scale, actions, commands):
    """The learners' normalised ``raw_actions`` (B, F_learn, 2) clipped to [−1, 1] into
    ``actions`` and, times ``scale`` (2,), into their robots' slots of ``commands`` (B, R, 2),
    whose other slots hold the scripted commands. Returns False, changing nothing, when an
    action or a scripted command is not finite."""
    for value in raw_actions.flat:
        if not math.isfinite(value):
            return False
    for value in commands.flat:  # the learners' slots hold their last (finite) commands
        if not math.isfinite(value):
            return False
    for b in range(raw_actions.shape[0]):
        for j in range(raw_actions.shape[1]):
            for c in range(2):
                clipped = min(max(raw_actions[b, j, c], -1.0), 1.0)
                actions[b, j, c] = clipped
                commands[b, 1 + learners[j], c] = clipped * scale[c]
    return True


@njit(cache=True)
def score_and_lead(sim, motion, errors, options, observe, learners, actions, limits, reward, out,
                   leader, teammates, rows, max_steps, commands, flags):  # fmt: skip
    """After the physics of a control step: :func:`~formation_env.outcome.observe_and_score`,
    then :func:`lead` on the new measurement (``rows`` all True), which leaves the next step's
    scripted commands in ``commands``; ``flags`` (2, B) = (terminated, truncated after
    ``max_steps``)."""
    observe_and_score(sim, motion, errors, options, observe, learners, actions, limits, reward,
                      out)  # fmt: skip
    lead(leader, teammates, motion, errors, sim.parents, sim.desired_distance,
         sim.desired_bearing, sim.steps, rows, commands)  # fmt: skip
    for b in range(flags.shape[1]):
        flags[0, b] = out.code[b] > 0
        flags[1, b] = sim.steps[b] >= max_steps
