"""Kanayama's tracking law for the leader on a time-parametrised reference (paper A's leader).

Kanayama, Kimura, Miyazaki & Noguchi (1990), "A stable tracking control method for an
autonomous mobile robot". The reference (x_r, y_r, θ_r, v_r, ω_r) is the path's
``reference(t)`` at the view's time t; the tracking error in the ROBOT frame is

    e_x =  cos θ (x_r − x) + sin θ (y_r − y)
    e_y = −sin θ (x_r − x) + cos θ (y_r − y)
    e_θ = wrap(θ_r − θ)

and the command is

    v = v_r cos e_θ + k_x e_x,        ω = ω_r + v_r (k_y e_y + k_θ sin e_θ),

clipped to v_min ≤ v ≤ v_max, |ω| ≤ ω_max (paper A: 0 ≤ v_L ≤ 0.8 m/s, |ω_L| ≤ 0.15 rad/s;
these clips are the leader bounds the followers' sliding-mode design assumes).
Derivation: docs/sliding_mode.md.

The controlled point is the leader's axle centre P0 (the unicycle point whose velocity is
along the heading): the view's reference point on the kinematic plant, Pc − d·(cos θ, sin θ)
on the dynamic plants, where the command goes through the inner wheel-speed PI loop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from baselines.base import Policy
from formation_env.measure import HEADING, POSITION
from formation_env.observe import FormationView
from formation_env.paths import Path, PathPool
from formation_env.paths import make as make_path

_TWO_PI = 2.0 * math.pi


def _finite(owner: str, field: str, value: Any, low: float, high: float = math.inf) -> float:
    """``value`` as a float in [low, high], else ``ValueError`` naming the field and range."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{owner}.{field} = {value!r} must be a real number in [{low}, {high}]")
    number = float(value)
    if not (math.isfinite(number) and low <= number <= high):
        raise ValueError(
            f"{owner}.{field} = {value!r} is outside the allowed range [{low}, {high}]"
        )
    return number


class Kanayama(Policy):
    """Leader: Kanayama tracking of the path's time reference, with clipped (v, ω).

    The path comes from ``path`` (a :class:`~formation_env.paths.Path`, a name or a spec dict) or
    from ``scenario`` (its ``make_path()``); ``path`` wins when both are given. The view carries
    no path, so one of them is required before ``reset`` (or assign the ``path`` attribute).

    Args:
        path: the reference path, or None.
        scenario: a :class:`~formation_env.scenario.Scenario` whose path to track, or None.
        k_x: along-track gain (1/s), ≥ 0. k_y: cross-track gain (1/m²), ≥ 0.
        k_theta: heading gain (1/m), ≥ 0.
        min_speed, max_speed: the forward-speed clip (m/s), min_speed ≤ max_speed.
        max_turn_rate: the turn-rate clip |ω| ≤ max_turn_rate (rad/s), > 0.

    After each ``act`` the attribute ``last_error`` holds the (B, 3) robot-frame error
    (e_x m, e_y m, e_θ rad) and ``last_command`` the (B, 2) command before clipping. In the
    env's fused step (:meth:`fused_law`) the law acts at the end of each step, on the new
    measurement: the two arrays then hold the values behind the NEXT step's command, and are
    the same arrays filled in place (copy them to keep a history).
    """

    name = "kanayama"
    description = "Kanayama tracking of a time-parametrised path reference (paper A leader)"
    role = "leader"
    action_type = "unicycle"
    plants = ("kinematic", "rigid", "slip")

    def __init__(
        self,
        path: Path | str | dict[str, Any] | None = None,
        scenario: Any = None,
        k_x: float = 1.0,
        k_y: float = 0.3,
        k_theta: float = 1.0,
        min_speed: float = 0.0,
        max_speed: float = 0.8,
        max_turn_rate: float = 0.15,
    ) -> None:
        owner = self.name
        self.gains = (
            _finite(owner, "k_x", k_x, 0.0, 1e6),
            _finite(owner, "k_y", k_y, 0.0, 1e6),
            _finite(owner, "k_theta", k_theta, 0.0, 1e6),
        )
        self.min_speed = _finite(owner, "min_speed", min_speed, -100.0, 100.0)
        self.max_speed = _finite(owner, "max_speed", max_speed, self.min_speed, 100.0)
        self.max_turn_rate = _finite(owner, "max_turn_rate", max_turn_rate, 0.0, 100.0)
        if self.max_turn_rate == 0.0:
            raise ValueError(f"{owner}.max_turn_rate = 0 is outside the allowed range (0, 100]")
        if path is not None:
            self.path: Path | PathPool | None = make_path(path)
        elif scenario is not None:
            self.path = scenario.make_path_pool()  # one entry per formation (path_index)
        else:
            self.path = None
        self.last_error: np.ndarray | None = None
        self.last_command: np.ndarray | None = None

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        super().reset(view, mask)
        if self.path is None:
            raise ValueError(
                "kanayama.path is None: pass path= (a Path, name or spec) or scenario= to the "
                "constructor, or assign the path attribute before reset"
            )

    def fused_law(self, view: FormationView) -> Any:
        """This law for the env's fused step (``baselines.fused_step.LeaderLaw``), or None when
        a path of the family has no compiled reference (a user's own ``Path`` class) or a
        subclass replaced ``act``. On that route ``last_error`` and ``last_command`` are
        filled in place at every step."""
        from baselines import fused_step

        if type(self).act is not Kanayama.act:
            return None  # (a subclass with its own act runs that act)
        if self.path is None:
            self.reset(view)  # says what is missing
        if not isinstance(self.path, PathPool):
            self.path = PathPool([self.path])
        frame = self.path.compiled_frame()
        if frame is None:
            return None
        batch = view.batch_size
        if self.last_error is None or self.last_error.shape != (batch, 3):
            self.last_error, self.last_command = np.zeros((batch, 3)), np.zeros((batch, 2))
        offset = view.robot.com_offset if view.plant != "kinematic" else 0.0
        gains = np.array([*self.gains, self.min_speed, self.max_speed, self.max_turn_rate,
                          offset, view.control_dt])  # fmt: skip
        return fused_step.LeaderLaw(
            fused_step.KANAYAMA, frame.arrays, np.zeros(batch, np.int64),
            self.path.formation_index(view.path_index, batch),
            view.leader_speed, np.zeros(8), np.zeros(4), gains, self.last_error,
            self.last_command,
        )  # fmt: skip

    def act(self, view: FormationView) -> np.ndarray:
        """(B, 1, 2) leader command (v m/s, ω rad/s), clipped to the leader bounds."""
        if self.path is None:
            self.reset(view)
        if not isinstance(self.path, PathPool):  # a Path assigned after construction
            self.path = PathPool([self.path])
        reference = self.path.reference_array(view.time, view.path_index)
        offset = view.robot.com_offset if view.plant != "kinematic" else 0.0
        batch = view.batch_size
        self.last_error, self.last_command = np.empty((batch, 3)), np.empty((batch, 2))
        command = np.empty((batch, 1, 2))
        bounds = (self.min_speed, self.max_speed, self.max_turn_rate)
        _tracking_commands(
            view.motion, reference, self.gains, offset, bounds, self.last_error,
            self.last_command, command,
        )  # fmt: skip
        return command


@njit(cache=True)
def _tracking_commands(motion, reference, gains, offset, bounds, error, unclipped, out):
    """Kanayama's law (the module docstring) for the leader, robot 0 of ``motion`` (B, R,
    channels), per formation in scalar code, into ``error`` (B, 3), ``unclipped`` (B, 2) and
    ``out`` (B, 1, 2) = the command clipped to ``bounds`` = (v_min, v_max, ω_max). The
    controlled point is the axle centre P0 = the measured point − ``offset`` (cos θ, sin θ)
    (offset d on the dynamic plants, whose measured point is Pc; 0 on the kinematic
    plant)."""
    k_x, k_y, k_theta = gains[0], gains[1], gains[2]
    for b in range(reference.shape[0]):
        theta = motion[b, 0, HEADING]
        cos_t, sin_t = math.cos(theta), math.sin(theta)
        x = motion[b, 0, POSITION] - offset * cos_t
        y = motion[b, 0, POSITION + 1] - offset * sin_t
        dx, dy = reference[b, 0] - x, reference[b, 1] - y
        e_x = cos_t * dx + sin_t * dy
        e_y = -sin_t * dx + cos_t * dy
        e_theta = math.pi - ((math.pi - (reference[b, 2] - theta)) % _TWO_PI)
        v_r, w_r = reference[b, 3], reference[b, 4]
        v = v_r * math.cos(e_theta) + k_x * e_x
        w = w_r + v_r * (k_y * e_y + k_theta * math.sin(e_theta))
        error[b, 0], error[b, 1], error[b, 2] = e_x, e_y, e_theta
        unclipped[b, 0], unclipped[b, 1] = v, w
        out[b, 0, 0] = min(max(v, bounds[0]), bounds[1])
        out[b, 0, 1] = min(max(w, -bounds[2]), bounds[2])
