"""The leader's dynamic path following (docs/controllers.md, paper B 4.1).

Outputs: h1 = signed lateral distance of the leader's look-ahead point P from the active path
segment (left positive), h2 = forward speed v0, driven to (0, v_d).

With the path's unit tangent t̂, normal n̂ and curvature κ at the closest point, a = t̂·Ṗ and
ṡ = a/(1 − κ h1) (arc-length rate of the closest point):
    ḣ1 = n̂·Ṗ,   ḧ1 = n̂·P̈ − κ a ṡ,
    h⃛1 = n̂·P⃛ − κ ṡ t̂·P̈ − κ [2 a ȧ/(1 − κ h1) + a² κ ḣ1/(1 − κ h1)²],  ȧ = t̂·P̈ + κ ṡ ḣ1
(exact for lines and circles; terms in dκ/ds are neglected on other paths).

- ``leader_io`` (the no-slip model): h1 relative degree 2, h2 degree 1; ḧ1 = −k_v ḣ1 − k_p h1,
  ḣ2 = −k_s (h2 − v_d).
- ``leader_slip`` (the slip model): one more derivative each; h⃛1 = −k_i ḧ1 − k_v ḣ1 − k_p h1,
  ḧ2 = −k_1 ḣ2 − k_0 (h2 − v_d).
Guards (docs/controllers.md): the decoupling determinant is ∝ cos(φ − θ_path) = n̂·n, exactly
0 when the L corner switches segments: it is floored at ``min_alignment`` in the decoupling
matrix only (so the turn is always toward the new segment); the slip law inverts the traction
gains in damped form; torques saturate at τ_max.
Segment switching: the next segment is taken when the look-ahead point's projection passes the
end of the active one (``Path.advance``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from baselines import leader_compiled, models
from baselines.base import Policy, masked_index
from formation_env import paths
from formation_env.measure import FORWARD_SPEED, HEADING, LOOK_AHEAD, LOOK_AHEAD_VELOCITY, TURN_RATE
from formation_env.observe import FormationView, told_motion


def _gain_row(owner: str, field: str, gains: Any, count: int) -> np.ndarray:
    """``gains`` as a (count,) float array of finite numbers, else ``ValueError`` naming it."""
    row = np.asarray(gains, dtype=float) if np.ndim(gains) == 1 else None
    if row is None or row.shape != (count,) or not np.isfinite(row).all():
        raise ValueError(f"{owner}.{field} = {gains!r} must be {count} finite numbers")
    return row


class _PathFollower(Policy):
    role = "leader"
    action_type = "torque"

    def __init__(self, path: Any = None, scenario: Any = None, min_alignment: float = 0.1):
        if path is None and scenario is None:
            raise ValueError(f"{self.name}: give the path (a Path or spec) or the scenario")
        if not 0.0 < min_alignment <= 1.0:
            raise ValueError(
                f"{self.name}.min_alignment = {min_alignment!r} is outside the allowed range (0, 1]"
            )
        if path is not None:
            self.path = paths.PathPool([path])
        else:  # the scenario's path family, one entry per formation (view.path_index)
            self.path = scenario.make_path_pool()
        self.min_alignment = min_alignment
        self.segment: np.ndarray | None = None

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        super().reset(view, mask)
        points, paths = view.look_ahead[:, 0], view.path_index
        if self.segment is None or mask is None:
            self.segment = self.path.query(points, index=paths).segment
        else:  # query only the formations being reset (one numpy query per path in use)
            index = masked_index(view.batch_size, mask)
            self.segment[index] = self.path.query(points[index], index=paths[index]).segment

    def _gain_row(self) -> np.ndarray:
        raise NotImplementedError

    def fused_law(self, view: FormationView) -> Any:
        """This law for the env's fused step (``baselines.fused_step.LeaderLaw``: its
        constants and this policy's segments, which the step then advances), or None when
        the path family has no compiled frame, the policy was not reset or a subclass
        replaced ``act``."""
        from baselines import fused_step

        frame = self.path.compiled_frame()
        law = LeaderIO if self.fused_kind == fused_step.LEADER_IO else LeaderSlip
        if frame is None or self.segment is None or type(self).act is not law.act:
            return None  # (a subclass with its own act runs that act)
        self.segment = np.array(self.segment, dtype=np.int64)  # writable, C order: the step's
        rows = models.model_row(view.robot), models.traction_row(view.traction)
        return fused_step.LeaderLaw(
            self.fused_kind, frame.arrays, self.segment,
            self.path.formation_index(view.path_index, view.batch_size), view.leader_speed,
            *rows, self._gain_row(),
        )  # fmt: skip


class LeaderIO(_PathFollower):
    """Path following by input-output linearisation on the no-slip model (slip-unaware)."""

    name = "leader_io"
    description = "dynamic path following, I/O linearisation on the no-slip model (paper B)"
    plants = ("rigid", "slip")
    requires = {"model": "rigid"}

    def __init__(
        self,
        path: Any = None,
        scenario: Any = None,
        stiffness: float = 0.5,
        damping: float = 2.0,
        speed_gain: float = 2.0,
        min_alignment: float = 0.1,
    ) -> None:
        super().__init__(path, scenario, min_alignment)
        self.stiffness, self.damping, self.speed_gain = stiffness, damping, speed_gain
        self._model: tuple | None = None  # (robot, its parameters as the law's array)

    fused_kind = 0  # baselines.fused_step.LEADER_IO

    def _gain_row(self) -> np.ndarray:
        return np.array([self.stiffness, self.damping, self.speed_gain, self.min_alignment])

    def act(self, view: FormationView) -> np.ndarray:
        if self.segment is None:
            self.reset(view)
        motion = view.motion
        self.segment, lateral, path_heading, curvature = self.path.frame(
            motion[:, 0, LOOK_AHEAD : LOOK_AHEAD + 2], self.segment, view.path_index
        )
        if self._model is None or self._model[0] is not view.robot:
            self._model = view.robot, models.model_row(view.robot)
        gains = self.stiffness, self.damping, self.speed_gain, self.min_alignment
        torque = _io_torques(
            motion, lateral, path_heading, curvature, view.leader_speed, self._model[1], *gains
        )
        return torque[:, None, :]


@njit(cache=True)
def _io_torques(
    motion, lateral, path_heading, curvature, desired_speed, model, stiffness, damping,
    speed_gain, min_alignment,
):  # fmt: skip
    """LeaderIO's torques (B, 2) from the leader's channels of the motion buffer, per formation
    in scalar code; ``model`` = (M, I, Iw, r, b, d, L, τ_max). With L' = L + d:
    ḧ1 = [n̂·u, L' n̂·n] (v̇0, φ̈) + n̂·(v0 φ̇ n − L' φ̇² u) − κ a²/(1 − κ h1),  ḣ2 = v̇0;
    (v̇0, φ̈) of the no-slip model = gain τ + drift (baselines.models.rigid_body_acceleration):
    (M + 2Iw/r²) v̇0 = (τ1 + τ2)/r + M d φ̇²,  (I + M d² + 2Iw b²/r²) φ̈ = b(τ1 − τ2)/r − M d v0 φ̇."""
    mass, inertia, wheel_inertia, radius, half_axle, offset, look_ahead, torque_max = model
    arm = look_ahead + offset
    body_mass = mass + 2.0 * wheel_inertia / radius**2
    body_inertia = inertia + mass * offset**2 + 2.0 * wheel_inertia * half_axle**2 / radius**2
    out = np.empty((lateral.size, 2))
    for b in range(lateral.size):
        leader = motion[b, 0]
        tx, ty = math.cos(path_heading[b]), math.sin(path_heading[b])  # t̂; n̂ = (−ty, tx)
        ux, uy = math.cos(leader[HEADING]), math.sin(leader[HEADING])  # u; n = (−uy, ux)
        px, py = leader[LOOK_AHEAD_VELOCITY], leader[LOOK_AHEAD_VELOCITY + 1]
        along = tx * px + ty * py
        h1_dot = -ty * px + tx * py
        shrink = 1.0 - curvature[b] * lateral[b]
        v0, w = leader[FORWARD_SPEED], leader[TURN_RATE]
        normal_u = -ty * ux + tx * uy  # n̂·u
        normal_n = ty * uy + tx * ux  # n̂·n = cos(φ − θ_path)
        centripetal = v0 * w * normal_n - arm * w * w * normal_u  # n̂·(v0 φ̇ n − L' φ̇² u)
        wanted_h1 = -damping * h1_dot - stiffness * lateral[b]
        v0_dot = -speed_gain * (v0 - desired_speed[b])
        rhs = wanted_h1 - centripetal + curvature[b] * along * along / shrink
        turn_dot = (rhs - normal_u * v0_dot) / (arm * max(normal_n, min_alignment))
        push = (v0_dot - mass * offset * w * w / body_mass) * radius * body_mass  # τ1 + τ2
        twist = (turn_dot + mass * offset * v0 * w / body_inertia) * radius * body_inertia
        twist = twist / half_axle  # τ1 − τ2
        out[b, 0] = min(max(0.5 * (push + twist), -torque_max), torque_max)
        out[b, 1] = min(max(0.5 * (push - twist), -torque_max), torque_max)
    return out


class LeaderSlip(_PathFollower):
    """Slip-sensitive path following: third order in h1, second in v0, on the slip model."""

    name = "leader_slip"
    description = "dynamic path following, I/O linearisation on the slip model, known mu"
    plants = ("slip",)
    requires = {"model": "slip", "mu": True}

    def __init__(
        self,
        path: Any = None,
        scenario: Any = None,
        gains: tuple[float, float, float] = (50.0, 200.5, 102.0),
        speed_gains: tuple[float, float] = (200.5, 102.0),
        traction_damping: float = 0.05,
        min_alignment: float = 0.1,
    ) -> None:
        super().__init__(path, scenario, min_alignment)
        self.gains, self.speed_gains = gains, speed_gains
        self._gains = _gain_row(self.name, "gains", gains, 3)  # what the compiled law reads
        self._speed_gains = _gain_row(self.name, "speed_gains", speed_gains, 2)
        self.traction_damping = traction_damping
        self._rows: tuple | None = None  # (robot, traction, their rows for the compiled law)

    fused_kind = 1  # baselines.fused_step.LEADER_SLIP

    def _gain_row(self) -> np.ndarray:
        return np.concatenate([self._gains, self._speed_gains,
                               [self.traction_damping, self.min_alignment]])  # fmt: skip

    def act(self, view: FormationView) -> np.ndarray:
        if self.segment is None:
            self.reset(view)
        motion = told_motion(view)  # the slip model reads μ
        self.segment, lateral, path_heading, curvature = self.path.frame(
            motion[:, 0, LOOK_AHEAD : LOOK_AHEAD + 2], self.segment, view.path_index
        )
        if self._rows is None or self._rows[:2] != (view.robot, view.traction):
            rows = models.model_row(view.robot), models.traction_row(view.traction)
            self._rows = (view.robot, view.traction, *rows)
        torque = leader_compiled.slip_torques(
            motion, lateral, path_heading, curvature, view.leader_speed, self._rows[2],
            self._rows[3], self._gains, self._speed_gains, self.traction_damping,
            self.min_alignment,
        )  # fmt: skip
        return torque[:, None, :]
