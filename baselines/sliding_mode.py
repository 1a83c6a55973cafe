"""Sliding-mode followers of paper A (docs/sliding_mode.md): ``itvsmc``, ``smc``; (v, ω) commands.

Per follower j (direct leader k), outputs z = (l, ψ), errors e = (l − l_d, wrap(ψ − ψ_d)),
ż = G u + F (docs/geometry.md, L_F = L_L = the view's ``offset``; the leader's (v_L, ω_L) are its
broadcast ``forward_speed`` and ``turn_rate``). With ż_d = 0 (constant slots):

    ITVSMC  s = e + C ∫e + (A t + B)·1(t < t_f),   B = −e(0), A t_f = e(0)  →  s(0) = 0
    SMC     s = e + C ∫e                                                   →  s(0) = e(0)
    u = G⁻¹(−F − C e − A·1(t < t_f)) − G⁻¹ K sat(s/Φ),   Φ = 0.2 K  (per channel)

then |v| ≤ 3 m/s, |ω| ≤ 4 rad/s (the robot's bounds). t is the time since the policy's reset.
The integral is the left rectangle of the 1 ms zero-order hold, ∫e(t_k) = Σ_{i<k} e(t_i) Δt:
the command held over [t_k, t_k+1) cancels exactly the surface increment C e(t_k) Δt it
causes, so the discrete surface obeys s_{k+1} = s_k − K sat(s_k/Φ) Δt + O(Δt²).
ITVSMC's A, B, C, t_f, K, Φ are computed at reset from the bounds (:func:`design_itvsmc`);
SMC's C and K are set by hand. Derivations, budget modes, results: docs/sliding_mode.md.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.base import Policy, masked_index
from baselines.sliding_mode_compiled import sliding_mode_step
from formation_env.observe import FormationView

_TWO_PI = 2.0 * math.pi
BUDGETS = ("steady_state", "initial", "worst_case")
"""ITVSMC design modes: see :func:`design_itvsmc` and docs/sliding_mode.md."""
INITIAL_LEADER = ("first_command", "bounds", "broadcast")
"""What ITVSMC's t = 0 cap assumes of the leader: see ``ITVSMCDesign.initial_leader``."""
ON_INFEASIBLE = ("fallback", "raise")
"""What ITVSMC does with a design the bounds do not allow: see ``ITVSMCDesign.on_infeasible``."""
FALLBACK_L_FLOOR = 0.1
"""Fallback design: the separation floor l_min is this × min(l_d, l0), at least 0.05 m, where
the designed transient would bring the follower onto its leader's look-ahead point."""
PARAMETER_NAMES = ("A", "B", "C", "t_f", "K", "Phi")
"""Per-channel parameters; ``parameters()`` returns them as ``A1``, ``A2``, … (channel 1 = l)."""


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Wrap to (−π, π] (fast path for the hot loop)."""
    return math.pi - np.mod(math.pi - angle, _TWO_PI)


def _real(owner: str, field: str, value: Any, low: float, high: float, *, open_low: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{owner}.{field} = {value!r} must be a real number")
    number = float(value)
    inside = (number > low if open_low else number >= low) and number <= high
    if not (math.isfinite(number) and inside):
        bracket = "(" if open_low else "["
        raise ValueError(
            f"{owner}.{field} = {value!r} is outside the allowed range {bracket}{low}, {high}]"
        )
    return number


def _pair(owner: str, field: str, value: Any, low: float, *, open_low: bool) -> np.ndarray:
    """A scalar or a (channel 1, channel 2) pair as a (2,) array, each checked."""
    values = (value, value) if np.ndim(value) == 0 else tuple(value)
    if len(values) != 2:
        raise ValueError(f"{owner}.{field} = {value!r} must be a number or a pair of numbers")
    return np.array(
        [
            _real(owner, f"{field}[{i}]", v, low, 1e6, open_low=open_low)
            for i, v in enumerate(values)
        ]
    )


def _optional_bound(owner: str, field: str, value: Any) -> float | None:
    return None if value is None else _real(owner, field, value, 0.0, 1e3, open_low=True)


@dataclass(frozen=True)
class ITVSMCDesign:
    """What the ITVSMC parameters are computed from (units SI; bounds None = the robot's).

    Attributes:
        speed_bound: u1max, |v_F| bound (m/s); None: ``robot.speed_max`` (3).
        turn_rate_bound: u2max, |ω_F| bound (rad/s); None: ``robot.turn_rate_max`` (4).
        leader_speed_bound: V_L, the leader moves with 0 ≤ v_L ≤ V_L (m/s).
        leader_turn_rate_bound: W_L, |ω_L| ≤ W_L (rad/s).
        disturbance_bound: (D_v m/s, D_ω rad/s) bound of an additive input disturbance.
        margin: the budgets use margin × (u1max, u2max), in (0, 1].
        budget: "steady_state" (default), "initial" or "worst_case" (docs/sliding_mode.md).
        switch_ratio: x = C t_f (> 0); the t = 0 demand is C|e(0)|(1 + 1/x).
        max_surface_gain: cap on C (1/s): keeps the sliding dynamics below the boundary
            layer's attraction rate K/Φ = 1/boundary_ratio.
        reaching_gain: η = (η1 m/s, η2 rad/s) > 0, K_i = η_i + (disturbance in channel i).
        boundary_ratio: Φ = boundary_ratio × K (paper A: 0.2).
        initial_leader: what the exact t = 0 cap is built from (docs/sliding_mode.md §3):
            "first_command" (default) — the broadcast at reset AND the leader's first command,
            which the followers receive one step later: the policy then lowers C (and A) where
            that command needs it; "bounds" — any command within (V_L, W_L), decided at reset;
            "broadcast" — the broadcast at reset only (a leader at rest broadcasts (0, 0), and
            its first command can then break the cap).
        on_infeasible: "fallback" (default) — a follower whose design the bounds do not allow
            gets the fallback design of docs/sliding_mode.md ("Infeasible designs": its budget
            cap dropped, its l floor raised, the t = 0 cap skipped where the leader alone
            exceeds it), is flagged in ``design_details["feasible"]`` with a warning, and every
            other formation keeps its own design; "raise" — a ``ValueError`` naming the design
            field, for the whole batch.
    """

    speed_bound: float | None = None
    turn_rate_bound: float | None = None
    leader_speed_bound: float = 0.8
    leader_turn_rate_bound: float = 0.15
    disturbance_bound: Any = (0.0, 0.0)
    margin: float = 0.9
    budget: str = "steady_state"
    switch_ratio: float = 3.0
    max_surface_gain: float = 2.0
    reaching_gain: Any = (0.05, 0.02)
    boundary_ratio: float = 0.2
    initial_leader: str = "first_command"
    on_infeasible: str = "fallback"

    def __post_init__(self) -> None:
        owner = "itvsmc"
        set_ = object.__setattr__
        set_(self, "speed_bound", _optional_bound(owner, "speed_bound", self.speed_bound))
        set_(
            self,
            "turn_rate_bound",
            _optional_bound(owner, "turn_rate_bound", self.turn_rate_bound),
        )
        for name in ("leader_speed_bound", "leader_turn_rate_bound"):
            set_(self, name, _real(owner, name, getattr(self, name), 0.0, 1e3, open_low=False))
        dist = _pair(owner, "disturbance_bound", self.disturbance_bound, 0.0, open_low=False)
        set_(self, "disturbance_bound", tuple(float(d) for d in dist))
        set_(self, "margin", _real(owner, "margin", self.margin, 0.0, 1.0, open_low=True))
        if self.initial_leader not in INITIAL_LEADER:
            raise ValueError(
                f"itvsmc.initial_leader = {self.initial_leader!r} is not one of "
                f"{list(INITIAL_LEADER)}"
            )
        if self.on_infeasible not in ON_INFEASIBLE:
            raise ValueError(
                f"itvsmc.on_infeasible = {self.on_infeasible!r} is not one of {list(ON_INFEASIBLE)}"
            )
        if self.budget not in BUDGETS:
            raise ValueError(f"itvsmc.budget = {self.budget!r} is not one of {list(BUDGETS)}")
        for name in ("switch_ratio", "max_surface_gain"):
            set_(self, name, _real(owner, name, getattr(self, name), 0.0, 1e6, open_low=True))
        eta = _pair(owner, "reaching_gain", self.reaching_gain, 0.0, open_low=True)
        set_(self, "reaching_gain", tuple(float(g) for g in eta))
        set_(
            self,
            "boundary_ratio",
            _real(owner, "boundary_ratio", self.boundary_ratio, 0.0, 10.0, open_low=True),
        )


def leader_drift(
    v_lead: np.ndarray | float,
    w_lead: np.ndarray | float,
    bearing: np.ndarray,
    distance: np.ndarray,
    leader_offset: float,
) -> np.ndarray:
    """(..., 2) F of ż = G u + F for a leader moving with (v_L m/s, ω_L rad/s)."""
    cos_p, sin_p = np.cos(bearing), np.sin(bearing)
    spin = leader_offset * w_lead
    return np.stack(
        (-v_lead * cos_p - spin * sin_p, (v_lead * sin_p - spin * cos_p) / distance - w_lead),
        axis=-1,
    )


def _initial_drifts(
    design: ITVSMCDesign,
    broadcast_drift: np.ndarray,
    bearing: np.ndarray | None,
    distance: np.ndarray,
    leader_offset: float,
) -> list[np.ndarray]:
    """The drifts F the t = 0 command must fit: the broadcast one and, with
    ``design.initial_leader == "bounds"``, F of every corner of the leader's bound box
    (v_L ∈ {0, V_L}, ω_L ∈ {−W_L, W_L}): the leader's first command may be any of them and
    F is linear in (v_L, ω_L), so the corners bound every command in between."""
    drifts = [np.asarray(broadcast_drift, dtype=float)]
    if design.initial_leader != "bounds":
        return drifts
    if bearing is None:
        raise ValueError("design_itvsmc: initial_leader='bounds' needs initial_bearing (ψ0)")
    w_bound = design.leader_turn_rate_bound
    for v_lead in (0.0, design.leader_speed_bound):
        for w_lead in (-w_bound, w_bound):
            drifts.append(leader_drift(v_lead, w_lead, bearing, distance, leader_offset))
    return drifts


def initial_cap(
    initial_error: np.ndarray,
    distance: np.ndarray,
    relative_heading: np.ndarray,
    drift: np.ndarray,
    *,
    switch_ratio: float,
    bounds: tuple[float, float],
    follower_offset: float,
) -> np.ndarray:
    """(...) the largest C for which the exactly-known t = 0 command
    u(0) = G0⁻¹(−F) − C·G0⁻¹(e0 (1 + 1/x)) stays within ``bounds`` (margin × (u1max, u2max))
    for the leader drift F; raises when the leader part alone does not fit."""
    cap, fits = _initial_cap(initial_error, distance, relative_heading, drift,
                             switch_ratio=switch_ratio, bounds=bounds,
                             follower_offset=follower_offset)  # fmt: skip
    if not np.all(fits):
        raise ValueError(
            "itvsmc.margin: the leader's motion alone needs more than margin × the bounds at t = 0"
        )
    return cap


def _initial_cap(initial_error, distance, relative_heading, drift, *, switch_ratio, bounds,
                 follower_offset):  # fmt: skip
    """:func:`initial_cap` and the (...) mask of where the leader part alone fits (where it
    does not, the cap is inf: no C can help)."""
    e0 = np.asarray(initial_error, dtype=float)
    l0 = np.asarray(distance, dtype=float)
    cos_g, sin_g = np.cos(relative_heading), np.sin(relative_heading)
    peak = 1.0 + 1.0 / switch_ratio

    def inverse(w1: np.ndarray, w2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return cos_g * w1 - l0 * sin_g * w2, (sin_g * w1 + l0 * cos_g * w2) / follower_offset

    slope_v, slope_w = inverse(e0[..., 0] * peak, e0[..., 1] * peak)
    lead_v, lead_w = inverse(-drift[..., 0], -drift[..., 1])
    u1, u2 = bounds
    fits = (np.abs(lead_v) <= u1) & (np.abs(lead_w) <= u2)
    cap = np.full(l0.shape, np.inf)
    for lead, slope, bound in ((lead_v, slope_v, u1), (lead_w, slope_w, u2)):
        with np.errstate(divide="ignore", invalid="ignore"):
            limit = np.where(slope != 0.0, (bound + lead * np.sign(slope)) / np.abs(slope), np.inf)
        cap = np.minimum(cap, limit)
    return np.where(fits, cap, np.inf), np.broadcast_to(fits, l0.shape)


def design_itvsmc(
    design: ITVSMCDesign,
    initial_error: np.ndarray,
    distance: np.ndarray,
    relative_heading: np.ndarray,
    desired_distance: np.ndarray,
    initial_drift: np.ndarray,
    *,
    speed_bound: float,
    turn_rate_bound: float,
    follower_offset: float,
    leader_offset: float,
    control_dt: float,
    initial_bearing: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """ITVSMC parameters from the bounds and the initial state (docs/sliding_mode.md).

    Args:
        design: the design inputs.
        initial_error: (..., 2) e(0) = (l0 − l_d m, wrap(ψ0 − ψ_d) rad).
        distance, relative_heading: (...) l0 (m) and γ0 (rad) at t = 0.
        desired_distance: (...) l_d (m).
        initial_drift: (..., 2) F at t = 0 from the leader's broadcast (m/s, rad/s).
        speed_bound, turn_rate_bound: u1max (m/s), u2max (rad/s).
        follower_offset, leader_offset: L_F, L_L (m). control_dt: Δt (s).
        initial_bearing: (...) ψ0 (rad); needed with ``initial_leader="bounds"``, whose
            t = 0 cap covers every first command the leader may send (the default,
            "first_command", is completed by the ITVSMC policy at its first step).

    Returns:
        ``A``, ``B``, ``C``, ``t_f``, ``K``, ``Phi`` as (..., 2) arrays (channel 1 = l,
        channel 2 = ψ), plus (...) arrays ``l_min``, ``l_max`` (the separation range the
        design assumes), ``C_budget`` and ``C_initial`` (the two caps on C) and ``feasible``
        (False where the fallback design was used).

    Raises:
        ValueError: naming the design field when the bounds leave no room for a design
            (``design.on_infeasible == "raise"``; with "fallback" only the infeasible entries
            change, each entry's design depending on its own inputs alone).
    """
    strict = design.on_infeasible == "raise"
    e0 = np.asarray(initial_error, dtype=float)
    l0 = np.asarray(distance, dtype=float)
    gamma = np.asarray(relative_heading, dtype=float)
    l_d = np.broadcast_to(np.asarray(desired_distance, dtype=float), l0.shape)
    x, beta, margin = design.switch_ratio, design.boundary_ratio, design.margin
    u1, u2 = margin * speed_bound, margin * turn_rate_bound
    v_lead, w_lead = design.leader_speed_bound, design.leader_turn_rate_bound
    d_v, d_w = design.disturbance_bound
    eta1, eta2 = design.reaching_gain
    l_f, l_l = follower_offset, leader_offset
    e1, e2 = e0[..., 0], e0[..., 1]

    # Nominal motion on the surface: e(t) = e0 [(1 + 1/x) e^{-Ct} − 1/x] until t_f, then
    # e^{-C(t - t_f)} decay: e runs from e0 through 0 to e0·end and back to 0.
    peak = 1.0 + 1.0 / x
    end = peak * math.exp(-x) - 1.0 / x
    # Switching gains: K = η + disturbance seen in s-space (worst heading), and at least what
    # keeps one step of a stale leader broadcast (its command may jump across its whole range)
    # inside half the boundary layer.
    dist_1 = math.hypot(d_v, l_f * d_w)
    jump = v_lead + 2.0 * l_l * w_lead
    k1 = np.full(l0.shape, max(eta1 + dist_1, 2.0 * control_dt * jump / beta))
    phi1 = beta * k1
    l_min = l_d + np.minimum(e1, e1 * end) - 2.0 * phi1
    l_max = l_d + np.maximum(e1, e1 * end) + 2.0 * phi1
    too_close = l_min <= 0.0
    if strict and np.any(too_close):
        raise ValueError(
            "itvsmc.switch_ratio: the designed transient brings a follower onto its leader's "
            f"look-ahead point (l_min = {float(np.min(l_min)):.3g} m); raise switch_ratio"
        )
    feasible = ~too_close
    l_min = np.where(too_close, np.maximum(FALLBACK_L_FLOOR * np.minimum(l_d, l0), 0.05), l_min)
    k2 = np.maximum(eta2 + dist_1 / l_min, 2.0 * control_dt * (jump / l_min + 2.0 * w_lead) / beta)
    phi2 = beta * k2

    p1, p2 = np.abs(e1) * peak, np.abs(e2) * peak
    c_budget = np.full(l0.shape, np.inf)
    if design.budget != "initial":
        # The error-correcting part of u has |v| ≤ ‖(ρ1, l ρ2)‖ and |ω| ≤ ‖(ρ1, l ρ2)‖ / L_F for
        # any heading, ρ_i ≤ C p_i + K_i; what the leader's motion leaves for it is R.
        leader_norm = v_lead + w_lead * (l_max + l_l)
        if design.budget == "steady_state":  # follower moves with the formation, ω_F ≈ ω_L
            room = np.minimum(u1 - leader_norm, l_f * (u2 - w_lead))
        else:  # worst case: the leader part may point anywhere
            room = np.minimum(u1, l_f * u2) - leader_norm
        gain_norm2 = k1**2 + (l_max * k2) ** 2
        no_room = (room**2 <= gain_norm2) | (room <= 0.0)
        if strict and np.any(no_room):
            field = "budget" if design.budget == "worst_case" else "disturbance_bound"
            raise ValueError(
                f"itvsmc.{field}: the {design.budget!r} budget is infeasible: the leader bounds "
                f"(V_L + W_L (l_max + L_L) = {float(np.max(leader_norm)):.3g} m/s) and the "
                f"switching gains leave no room within margin × (u1max, L_F u2max) = "
                f"({u1:.3g} m/s, {l_f * u2:.3g} m/s)"
            )
        demand2 = p1**2 + (l_max * p2) ** 2
        cross = p1 * k1 + l_max**2 * p2 * k2
        root = np.sqrt(cross**2 + demand2 * np.maximum(room**2 - gain_norm2, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            c_budget = np.where(demand2 > 0.0, (root - cross) / demand2, np.inf)
        c_budget = np.where(no_room, np.inf, c_budget)  # fallback: the t = 0 cap alone
        feasible = feasible & ~no_room

    # The exactly-known t = 0 command: u(0) = G0⁻¹(−F0) − C·G0⁻¹(e0 (1 + 1/x)), s(0) = 0.
    c_initial = np.full(l0.shape, np.inf)
    for drift in _initial_drifts(design, initial_drift, initial_bearing, l0, l_l):
        cap, fits = _initial_cap(e0, l0, gamma, drift, switch_ratio=x, bounds=(u1, u2),
                                 follower_offset=l_f)  # fmt: skip
        if strict and not np.all(fits):
            raise ValueError(
                "itvsmc.margin: the leader's motion alone needs more than margin × the bounds "
                "at t = 0"
            )
        c_initial = np.minimum(c_initial, cap)
        feasible = feasible & fits

    c = np.minimum(np.minimum(c_budget, c_initial), design.max_surface_gain)
    t_f = x / c
    return {
        "A": e0 / t_f[..., None],
        "B": -e0,
        "C": np.stack((c, c), axis=-1),
        "t_f": np.stack((t_f, t_f), axis=-1),
        "K": np.stack((k1, k2), axis=-1),
        "Phi": np.stack((phi1, phi2), axis=-1),
        "l_min": l_min,
        "l_max": l_max,
        "C_budget": c_budget,
        "C_initial": c_initial,
        "feasible": np.broadcast_to(feasible, l0.shape).copy(),
    }


class _SlidingMode(Policy):
    """Shared law: surface, equivalent control, boundary-layer switching, clip, internals.

    After each ``act``, ``last_internals`` holds (B,) ``time`` (s since reset) and (B, F, 2)
    arrays ``error`` (e1 m, e2 rad), ``surface`` (s1, s2), ``command`` (v, ω) BEFORE the clip
    and ``clipped`` (v, ω) as returned.
    """

    role = "followers"
    action_type = "unicycle"
    plants = ("kinematic", "rigid", "slip")

    def __init__(self, speed_bound: float | None, turn_rate_bound: float | None) -> None:
        self.speed_bound = _optional_bound(self.name, "speed_bound", speed_bound)
        self.turn_rate_bound = _optional_bound(self.name, "turn_rate_bound", turn_rate_bound)
        self._integral: np.ndarray | None = None
        self.last_internals: dict[str, np.ndarray] = {}

    # --- per-episode state ---------------------------------------------------------------
    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        super().reset(view, mask)
        shape = (*view.distance.shape, 2)
        if mask is None or self._integral is None or self._integral.shape != shape:
            self._integral = np.zeros(shape)
            self._start = np.zeros(shape[0])
            # one (6, B, F, 2) array, the parameters its views (the fused step reads it whole)
            self._surface = np.zeros((len(PARAMETER_NAMES), *shape))
            self._params = dict(zip(PARAMETER_NAMES, self._surface, strict=True))
            mask = None
        index = masked_index(view.batch_size, mask)
        self._bounds = np.array(
            [
                self.speed_bound if self.speed_bound is not None else view.robot.speed_max,
                self.turn_rate_bound
                if self.turn_rate_bound is not None
                else view.robot.turn_rate_max,
            ]
        )
        self._integral[index] = 0.0
        self._start[index] = view.time[index]
        self._design(view, index)

    def _design(self, view: FormationView, index: np.ndarray) -> None:
        raise NotImplementedError

    def parameters(self) -> dict[str, np.ndarray]:
        """``A1, A2, B1, B2, C1, C2, t_f1, t_f2, K1, K2, Phi1, Phi2``: (B, F) arrays."""
        if self._integral is None:
            raise ValueError(f"{self.name}: parameters() needs a reset first")
        return {
            f"{name}{channel + 1}": self._params[name][..., channel].copy()
            for name in PARAMETER_NAMES
            for channel in (0, 1)
        }

    # --- the law -------------------------------------------------------------------------
    @staticmethod
    def errors(view: FormationView) -> np.ndarray:
        """(B, F, 2) e = (l − l_d, wrap(ψ − ψ_d))."""
        error = np.empty((*view.distance.shape, 2))
        error[..., 0] = view.distance - view.desired_distance
        error[..., 1] = _wrap(view.bearing - view.desired_bearing)
        return error

    @staticmethod
    def drift(view: FormationView) -> np.ndarray:
        """(B, F, 2) F of ż = G u + F from each direct leader's broadcast (v_L, ω_L)."""
        parents = view.parents[1:]
        v_lead, w_lead = view.forward_speed[:, parents], view.turn_rate[:, parents]
        return leader_drift(v_lead, w_lead, view.bearing, view.distance, view.offset)

    def act(self, view: FormationView) -> np.ndarray:
        """(B, F, 2) commands (v m/s, ω rad/s), clipped to the bounds: one compiled call
        (baselines/sliding_mode_compiled.py; the numpy form of the law is the reference in
        tests/test_sliding_mode_compiled.py)."""
        if self._integral is None or self._integral.shape != (*view.distance.shape, 2):
            self.reset(view)
        p = self._params
        elapsed = view.time - self._start
        shape = self._integral.shape
        error, surface, command, clipped = np.empty((4, *shape))  # one allocation
        sliding_mode_step(
            view.motion, view.errors, view.parents, view.desired_distance, view.desired_bearing,
            float(view.offset), elapsed, float(view.control_dt), p["A"], p["B"], p["C"],
            p["t_f"], p["K"], p["Phi"], self._integral, self._bounds, error, surface, command,
            clipped,
        )  # fmt: skip
        self.last_internals = {
            "time": elapsed,
            "error": error,
            "surface": surface,
            "command": command,
            "clipped": clipped,
        }
        return clipped

    def fused_law(self, view: FormationView, slots: np.ndarray) -> Any:
        """This law for the env's fused step, driving the followers ``slots`` (0-based), with
        this policy's own parameters, integral and reset times (and ``itvsmc``'s formations
        that wait for the leader's first broadcast: the env tightens their design with
        :meth:`ITVSMC.tighten_first` when it arrives): ``baselines.fused_step.TeammateLaw``.
        None for subclasses with their own ``act``. On that route ``last_internals`` holds
        arrays the step fills in place, at its end, for the command of the next step (as
        ``act`` would on the step's view)."""
        from baselines import fused_step

        if type(self) not in (SMC, ITVSMC):
            return None
        if self._integral is None or self._integral.shape != (*view.distance.shape, 2):
            self.reset(view)
        law = np.array([view.offset, view.control_dt, *self._bounds], dtype=float)
        pending = getattr(self, "_pending", None)
        if pending is None or self.design.initial_leader != "first_command":
            pending = np.zeros(0, dtype=bool)
        shape = self._integral.shape
        held = getattr(self, "_fused_internals", None)  # kept across partial resets
        if held is None or held[1].shape != (4, *shape):
            held = self._fused_internals = (np.zeros(shape[0]), np.zeros((4, *shape)))
        time, internals = held
        self.last_internals = {"time": time, "error": internals[0], "surface": internals[1],
                               "command": internals[2], "clipped": internals[3]}  # fmt: skip
        return fused_step.TeammateLaw(
            fused_step.SLIDING_MODE, np.array(slots, dtype=np.int64), np.zeros(8), law,
            surface=self._surface, integral=self._integral, start=self._start, pending=pending,
            internal_time=time, internals=internals,
        )  # fmt: skip


class ITVSMC(_SlidingMode):
    """Integral time-varying sliding mode (paper A), parameters computed at every reset.

    Keyword arguments are the fields of :class:`ITVSMCDesign` (bounds, leader bounds,
    ``disturbance_bound``, ``margin``, ``budget``, ``switch_ratio``, ``max_surface_gain``,
    ``reaching_gain``, ``boundary_ratio``, ``initial_leader``). After ``reset``,
    ``parameters()`` gives the computed A_i, B_i, C_i, t_fi, K_i, Φ_i per follower and
    ``design_details`` the assumed l range and the caps on C.
    """

    name = "itvsmc"
    description = "integral time-varying sliding mode, parameters computed from bounds (paper A)"

    def __init__(self, **design: Any) -> None:
        valid = sorted(ITVSMCDesign.__dataclass_fields__)
        unknown = sorted(set(design) - set(valid))
        if unknown:
            raise ValueError(f"itvsmc: unknown parameter(s) {unknown}; valid: {valid}")
        self.design = ITVSMCDesign(**design)
        super().__init__(self.design.speed_bound, self.design.turn_rate_bound)
        self.design_details: dict[str, np.ndarray] = {}

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        shape = view.distance.shape
        initial = getattr(self, "_initial", None)
        if mask is None or initial is None or initial["distance"].shape != shape:
            self._pending = np.zeros(shape[0], dtype=bool)
            self._initial = {k: np.zeros((*shape, 2) if k == "error" else shape)
                             for k in ("error", "distance", "gamma", "bearing")}  # fmt: skip
        super().reset(view, mask)

    def act(self, view: FormationView) -> np.ndarray:
        if self._integral is None or self._integral.shape != (*view.distance.shape, 2):
            self.reset(view)  # a new batch shape: design afresh (as _SlidingMode.act would)
        self.tighten_first(view)
        return super().act(view)

    def tighten_first(self, view: FormationView) -> np.ndarray:
        """Tighten the design of the formations whose leader's first command is in this
        view's broadcast (``initial_leader="first_command"``; see :meth:`_tighten`); their
        indices, (k,) int64 (empty when none)."""
        first = np.zeros(0, dtype=np.int64)
        if self._pending.any():
            first = np.flatnonzero(self._pending & (view.time > self._start))
            if first.size:  # the leader's first command is in this view's broadcast
                self._tighten(view, first)
        return first

    def _tighten(self, view: FormationView, index: np.ndarray) -> None:
        """Lower C (and A, t_f) of the formations ``index`` where the leader's first command,
        now broadcast, needs it for the t = 0 command to fit (the t = 0 geometry, that
        command's drift); s moves by O(Δt) at the change, far inside Φ."""
        self._pending[index] = False
        parents = view.parents[1:]
        v_lead = view.forward_speed[index][:, parents]
        w_lead = view.turn_rate[index][:, parents]
        start = {k: v[index] for k, v in self._initial.items()}
        drift = leader_drift(v_lead, w_lead, start["bearing"], start["distance"], view.offset)
        margin = self.design.margin
        cap, fits = _initial_cap(
            start["error"], start["distance"], start["gamma"], drift,
            switch_ratio=self.design.switch_ratio,
            bounds=(margin * float(self._bounds[0]), margin * float(self._bounds[1])),
            follower_offset=view.offset,
        )  # fmt: skip
        if not fits.all():
            # The leader's first command alone needs more than margin × the bounds for these
            # followers: no C can help them now (initial_leader="bounds" refuses such a design
            # at reset); they keep their design, flagged, and every other follower is tightened.
            self.design_details["feasible"][index] &= fits
            warnings.warn(
                f"itvsmc: the leader's first command alone exceeds margin × the bounds for "
                f"{int(np.count_nonzero(~fits))} follower(s); the t = 0 cap cannot cover it "
                "(use initial_leader='bounds' to refuse at reset)",
                stacklevel=4,  # _tighten, tighten_first, act: its caller
            )
        p = self._params
        c = np.minimum(p["C"][index][..., 0], cap)
        t_f = self.design.switch_ratio / c
        p["C"][index] = np.stack((c, c), axis=-1)
        p["t_f"][index] = np.stack((t_f, t_f), axis=-1)
        p["A"][index] = start["error"] / t_f[..., None]
        details = self.design_details["C_initial"]
        details[index] = np.minimum(details[index], cap)

    def _design(self, view: FormationView, index: np.ndarray) -> None:
        error = self.errors(view)[index]
        if self.design.initial_leader == "first_command":
            self._pending[index] = True
            initial = self._initial
            initial["error"][index] = error
            initial["distance"][index] = view.distance[index]
            initial["gamma"][index] = view.relative_heading[index]
            initial["bearing"][index] = view.bearing[index]
        computed = design_itvsmc(
            self.design,
            error,
            view.distance[index],
            view.relative_heading[index],
            view.desired_distance,
            self.drift(view)[index],
            speed_bound=float(self._bounds[0]),
            turn_rate_bound=float(self._bounds[1]),
            follower_offset=view.offset,
            leader_offset=view.offset,
            control_dt=view.control_dt,
            initial_bearing=view.bearing[index],
        )
        for name in PARAMETER_NAMES:
            self._params[name][index] = computed[name]
        shape = view.distance.shape
        for name in ("l_min", "l_max", "C_budget", "C_initial", "feasible"):
            if name not in self.design_details or self.design_details[name].shape != shape:
                self.design_details[name] = np.full(shape, True if name == "feasible" else np.nan)
            self.design_details[name][index] = computed[name]
        infeasible = int(np.count_nonzero(~computed["feasible"]))
        if infeasible:
            warnings.warn(
                f"itvsmc: {infeasible} of {computed['feasible'].size} follower designs are "
                "infeasible within the bounds (a leader too fast for margin × the bounds, or a "
                "transient onto the leader); they run the fallback design (docs/sliding_mode.md, "
                "'Infeasible designs'), the others their own",
                stacklevel=3,
            )


class SMC(_SlidingMode):
    """Conventional integral sliding mode: s = e + C∫e (reaching phase from s(0) = e(0)).

    Args:
        surface_gain: C = (C1 1/s, C2 1/s), or one number for both; > 0.
        switching_gain: K = (K1 m/s, K2 rad/s), or one number for both; > 0.
        boundary_ratio: Φ = boundary_ratio × K (paper A: 0.2).
        speed_bound, turn_rate_bound: the clip (m/s, rad/s); None: the robot's bounds.

    The defaults are hand-set, one set for every follower, as a classical-SMC user would pick
    them (docs/sliding_mode.md): C = 0.3 s⁻¹ (a ~3 s time constant, comparable to the rates
    ITVSMC computes for paper A's far followers) and K = (0.2 m/s, 0.1 rad/s), twice paper A's
    disturbance amplitude, so the reaching condition holds under A3's disturbance.
    """

    name = "smc"
    description = "conventional integral sliding mode, hand-set gains (paper A's comparison)"

    def __init__(
        self,
        surface_gain: float | Sequence[float] = (0.3, 0.3),
        switching_gain: float | Sequence[float] = (0.2, 0.1),
        boundary_ratio: float = 0.2,
        speed_bound: float | None = None,
        turn_rate_bound: float | None = None,
    ) -> None:
        self.surface_gain = _pair("smc", "surface_gain", surface_gain, 0.0, open_low=True)
        self.switching_gain = _pair("smc", "switching_gain", switching_gain, 0.0, open_low=True)
        self.boundary_ratio = _real(
            "smc", "boundary_ratio", boundary_ratio, 0.0, 10.0, open_low=True
        )
        super().__init__(speed_bound, turn_rate_bound)

    def _design(self, view: FormationView, index: np.ndarray) -> None:
        p = self._params
        p["A"][index] = 0.0
        p["B"][index] = 0.0
        p["t_f"][index] = 0.0  # no shifting term: 1(t < 0) is never true
        p["C"][index] = self.surface_gain
        p["K"][index] = self.switching_gain
        p["Phi"][index] = self.boundary_ratio * self.switching_gain
