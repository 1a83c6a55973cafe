"""A traction-aware formation speed (docs/beyond.md): paper B's "an arbitrarily high speed
cannot be achieved if there is not enough traction … our approach … will be able to adjust speed
to keep the formation stable", as a leader policy wrapping any other.

Per formation, every control step, from what the robots measure:
- the friction use of each robot, η = |a_c| / (μ g): its IMU's horizontal acceleration over the
  most the ground can give (μ as the laws are told, ``FormationView.mu``);
- the formation error, the largest |l − l_d| of its followers.
The governor lowers the speed factor s ∈ [s_min, 1] toward
    s* = min(1 − k_η max(0, max η − η₀) − k_e max(0, max |l − l_d| − e₀), v_corner / v_d)
at most ``slow_rate`` per second and raises it back at most ``recover_rate`` per second; the
wrapped leader law is handed the desired speed s v_d (its own path following is unchanged), and
the followers see the slower leader in its broadcast as always. The corner preview
(:meth:`LeaderSpeedGovernor.corner_speed`) needs the path (``path`` or ``scenario``); without
either only the friction-use and error terms act. It is sized for the whole formation, not the
leader alone: a follower w metres outside the leader's path runs a turn of Δθ over ℓ metres on
a radius larger by w, so it must go 1 + w Δθ/ℓ times faster than the leader and uses that much
more friction at the same leader speed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import baselines
from baselines.base import Policy, masked_index
from formation_env import paths
from formation_env.observe import FormationView
from formation_env.params import GRAVITY


def _positive(name: str, value: float, low: float, high: float) -> float:
    value = float(value)
    if not low <= value <= high:  # NaN fails the comparison
        raise ValueError(
            f"leader_speed_governor.{name} = {value!r} is outside the allowed range "
            f"[{low:g}, {high:g}]"
        )
    return value


PREVIEW_HORIZON = 500.0
"""m of each path sampled for the preview (beyond it the path counts as straight)."""
STRAIGHT = 0.15
"""rad: a heading change within the preview below this is no turn."""


def formation_width(view: FormationView) -> float:
    """The largest lateral offset (m) of a desired slot from the leader's path: each follower's
    slot l_d (cos ψ_d, sin ψ_d) from its direct leader's, composed down the tree in the
    leader's frame (the formation at rest on a straight line)."""
    parents = view.parents
    lateral = np.zeros(parents.size)
    for j in range(1, parents.size):
        f = j - 1
        lateral[j] = lateral[parents[j]] + view.desired_distance[f] * np.sin(
            view.desired_bearing[f]
        )
    return float(np.abs(lateral).max())


class LeaderSpeedGovernor(Policy):
    """Any leader law with a traction-aware formation speed (see the module doc)."""

    name = "leader_speed_governor"
    description = "a leader law (default leader_io) whose speed drops when traction runs out"
    role = "leader"
    plants = ("rigid", "slip")  # those of the default wrapped law; an instance takes its law's
    requires = {"model": "rigid", "mu": True}

    def __init__(
        self,
        path=None,
        scenario=None,
        leader: str | Policy = "leader_io",
        friction_use: float = 0.5,
        friction_gain: float = 2.0,
        error_threshold: float = 0.5,
        error_gain: float = 0.5,
        min_factor: float = 0.1,
        slow_rate: float = 1.0,
        recover_rate: float = 0.1,
        corner_length: float = 1.0,
        braking_use: float = 0.3,
        preview: tuple[float, ...] = (2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0),
    ) -> None:
        if isinstance(leader, str):
            leader = baselines.make(leader, path=path, scenario=scenario)
        leader.check_role("leader")
        self.leader = leader
        self.action_type = leader.action_type
        self.plants = leader.plants
        self.requires = dict(leader.requires, mu=True)
        self.friction_use = _positive("friction_use", friction_use, 0.0, 10.0)
        self.friction_gain = _positive("friction_gain", friction_gain, 0.0, 1e3)
        self.error_threshold = _positive("error_threshold", error_threshold, 0.0, 1e3)
        self.error_gain = _positive("error_gain", error_gain, 0.0, 1e3)
        self.min_factor = _positive("min_factor", min_factor, 0.01, 1.0)
        self.slow_rate = _positive("slow_rate", slow_rate, 1e-6, 1e3)
        self.recover_rate = _positive("recover_rate", recover_rate, 1e-6, 1e3)
        self.corner_length = _positive("corner_length", corner_length, 1e-3, 1e3)
        self.braking_use = _positive("braking_use", braking_use, 1e-3, 1.0)
        self.preview = tuple(_positive("preview", d, 0.0, 1e3) for d in preview)
        self.path = (
            paths.PathPool([path])
            if path is not None
            else (scenario.make_path_pool() if scenario is not None else None)
        )
        self.factor: np.ndarray | None = None
        self._headings: list | None = None
        self._width: float | None = None  # the formation's widest slot beside the leader's path

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        super().reset(view, mask)
        self._width = formation_width(view)
        if self.factor is None or mask is None or self.factor.shape != (view.batch_size,):
            self.factor = np.ones(view.batch_size)
        else:
            self.factor[masked_index(view.batch_size, mask)] = 1.0
        self.leader.reset(self._governed(view), mask)

    def target(self, view: FormationView) -> np.ndarray:
        """s* (B,) of the module doc, before the rate limits."""
        offset = view.robot.look_ahead  # Pc's acceleration from the look-ahead point's
        u = np.stack([np.cos(view.heading), np.sin(view.heading)], axis=-1)
        n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        acc = (view.look_ahead_acceleration - offset * view.turn_acceleration[..., None] * n
               + offset * (view.turn_rate**2)[..., None] * u)  # fmt: skip
        use = np.linalg.norm(acc, axis=-1) / (np.maximum(view.mu, 1e-6) * GRAVITY)
        error = np.abs(view.distance - view.desired_distance).max(axis=1)
        drop = self.friction_gain * np.maximum(use.max(axis=1) - self.friction_use, 0.0)
        drop += self.error_gain * np.maximum(error - self.error_threshold, 0.0)
        wanted = 1.0 - drop
        if self.path is not None:
            corner = self.corner_speed(view) / np.maximum(view.leader_speed, 1e-6)
            wanted = np.minimum(wanted, corner)
        return np.clip(wanted, self.min_factor, 1.0)

    def corner_speed(self, view: FormationView) -> np.ndarray:
        """(B,) the fastest speed from which the leader can still slow for the turns ahead: a
        turn of Δθ (the path's heading change from the leader's closest point to ``preview``
        metres further) taken over ``corner_length`` metres ℓ at a friction use η₀ allows the
        formation's outermost robot, w metres beside the path (:func:`formation_width`),
        v_c = √(η₀ μ g ℓ / (Δθ (1 + w Δθ/ℓ))) at the leader, and braking at ``braking_use``
        μ g over the D metres before it allows √(v_c² + 2 a D)."""
        if self._headings is None:  # the unwrapped heading against arc length, once per path
            self._headings = []
            for path in self.path.paths:
                points = path.sample(5001, length=PREVIEW_HORIZON)
                steps = np.diff(points, axis=0)
                arc = np.concatenate([[0.0], np.cumsum(np.hypot(steps[:, 0], steps[:, 1]))])
                heading = np.unwrap(np.arctan2(steps[:, 1], steps[:, 0]))
                self._headings.append((arc[:-1], heading))
        here = self.path.query(view.look_ahead[:, 0], None, view.path_index)
        index = np.zeros(view.batch_size, int) if len(self.path) == 1 else view.path_index
        mu = np.maximum(view.mu[:, 0], 1e-6)[:, None]
        distance = np.asarray(self.preview, dtype=float)
        turn = np.empty((view.batch_size, distance.size))
        for k in np.unique(index):  # per path of the family: all its formations at once
            rows = index == k
            arc, heading = self._headings[int(k)]
            start = here.arc_length[rows]
            now = np.interp(start, arc, heading)[:, None]
            turn[rows] = np.abs(np.interp(start[:, None] + distance, arc, heading) - now)
        width = formation_width(view) if self._width is None else self._width
        outer = 1.0 + width * turn / self.corner_length  # the outermost robot's speed ratio
        with np.errstate(divide="ignore"):
            corner = self.friction_use * mu * GRAVITY * self.corner_length / (turn * outer)
        allowed = np.sqrt(corner + 2 * self.braking_use * mu * GRAVITY * distance)
        return np.where(turn < STRAIGHT, np.inf, allowed).min(axis=1)

    def _governed(self, view: FormationView) -> FormationView:
        factor = 1.0 if self.factor is None else self.factor
        return dataclasses.replace(view, leader_speed=view.leader_speed * factor)

    def act(self, view: FormationView) -> np.ndarray:
        if self.factor is None or self.factor.shape != (view.batch_size,):
            self.reset(view)
        step = view.control_dt
        wanted = self.target(view)
        braking = self.braking_use * view.mu[:, 0] * GRAVITY / np.maximum(view.leader_speed, 1e-6)
        slow = np.minimum(self.slow_rate, braking) * step  # never brake harder than allowed
        change = np.clip(wanted - self.factor, -slow, self.recover_rate * step)
        self.factor = np.nan_to_num(self.factor + change, nan=self.min_factor)
        return self.leader.act(self._governed(view))
