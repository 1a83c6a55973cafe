"""Follower l-ψ control (docs/controllers.md, paper B 4.2; Desai, Ostrowski & Kumar 2001).

Outputs z = (l, ψ) of each follower with respect to its direct leader K, errors
e = (l − l_d, wrap(ψ − ψ_d)); the desired outputs are constant.

- ``lpsi_kinematic``: unicycle, first order: u = G⁻¹(ν − F), ν = −a e.
- ``lpsi_io``: slip-UNaware, second order on the no-slip model: z̈ = −k_v ż − k_p e with the
  true pose rates; τ from z̈ = J (P̈_F(τ) − P̈_K) + remainder, P̈_F(τ) from the no-slip model.
- ``lpsi_slip``: slip-sensitive, third order on the slip model: z⃛ = −k_i z̈ − k_v ż − k_p e, with
  P⃛_F affine in τ through the traction slopes (damped inverse at peak slip).

The direct leader broadcasts its look-ahead point's position, velocity and acceleration, its
heading, turn rate and turn acceleration (all in the view); the third-order law also needs the
leader's jerk, which each follower differentiates from consecutive broadcasts. All three laws
run compiled (baselines/lpsi_compiled.py); their numpy forms are the references of
tests/test_lpsi_compiled.py.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines import lpsi_compiled, models
from baselines.base import Policy, masked_index
from formation_env import estimation
from formation_env.observe import FormationView, told_motion


def _check_positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{owner}.{name} = {value!r} is outside the allowed range (0, inf)")


class LPsiKinematic(Policy):
    """Desai's first-order l-ψ law for unicycles: (v, ω) = G⁻¹(ν − F), ν = −a ⊙ e."""

    name = "lpsi_kinematic"
    description = "l-psi feedback linearisation, first order, unicycle commands (Desai 2001)"
    action_type = "unicycle"

    def __init__(self, distance_gain: float = 1.0, bearing_gain: float = 1.0) -> None:
        _check_positive("lpsi_kinematic", distance_gain=distance_gain, bearing_gain=bearing_gain)
        self.gains = np.array([distance_gain, bearing_gain])

    def fused_law(self, view: FormationView, slots: np.ndarray) -> Any:
        """This law for the env's fused step, driving the followers ``slots`` (0-based):
        ``baselines.fused_step.TeammateLaw``; None when a subclass replaced ``act``."""
        from baselines import fused_step

        if type(self).act is not LPsiKinematic.act:
            return None
        gains = np.array([self.gains[0], self.gains[1], float(view.offset)])
        return fused_step.TeammateLaw(
            fused_step.LPSI_KINEMATIC, np.array(slots, dtype=np.int64), np.zeros(8), gains
        )

    def act(self, view: FormationView) -> np.ndarray:
        """G⁻¹(ν − F), compiled (baselines/lpsi_compiled.py; the numpy form of the law is the
        reference in tests/test_lpsi_compiled.py)."""
        return lpsi_compiled.kinematic_commands(
            view.motion, view.errors, view.parents, view.desired_distance, view.desired_bearing,
            float(view.offset), float(self.gains[0]), float(self.gains[1]),
        )  # fmt: skip


class _LPsiDynamic(Policy):
    """Shared plumbing of the dynamic l-ψ laws."""

    action_type = "torque"
    plants = ("rigid", "slip")

    def __init__(self, min_distance: float = 0.2) -> None:
        _check_positive(self.name, min_distance=min_distance)
        self.min_distance = min_distance


class LPsiIO(_LPsiDynamic):
    """Slip-unaware second-order l-ψ law on the no-slip model (paper B example 1)."""

    name = "lpsi_io"
    description = "l-psi input-output linearisation, second order, no-slip model (paper B)"
    requires = {"model": "rigid"}

    def __init__(
        self, stiffness: float = 0.5, damping: float = 2.0, min_distance: float = 0.2
    ) -> None:
        super().__init__(min_distance)
        _check_positive("lpsi_io", stiffness=stiffness, damping=damping)
        self.stiffness, self.damping = stiffness, damping
        self._model: tuple | None = None  # (robot, its parameters as the law's array)

    def act(self, view: FormationView) -> np.ndarray:
        """The torques of z̈ = −k_v ż − k_p e on the no-slip model, compiled
        (baselines/lpsi_compiled.py; the numpy form is the reference in
        tests/test_lpsi_compiled.py)."""
        if self._model is None or self._model[0] is not view.robot:
            self._model = view.robot, models.model_row(view.robot)
        return lpsi_compiled.io_torques(
            view.motion, view.errors, view.parents, view.desired_distance, view.desired_bearing,
            self._model[1], float(self.stiffness), float(self.damping), float(self.min_distance),
        )  # fmt: skip

    def fused_law(self, view: FormationView, slots: np.ndarray) -> Any:
        """This law for the env's fused step, driving the followers ``slots`` (0-based):
        ``baselines.fused_step.TeammateLaw``; None when a subclass replaced ``act``."""
        from baselines import fused_step

        if type(self).act is not LPsiIO.act:
            return None  # a subclass with its own act runs that act
        gains = np.array([self.stiffness, self.damping, self.min_distance], dtype=float)
        return fused_step.TeammateLaw(
            fused_step.LPSI_IO, np.array(slots, dtype=np.int64), models.model_row(view.robot),
            gains,
        )  # fmt: skip


PAPER_FAST_POLE = 100.0
"""rad/s: paper B's third-order design, (s + 100)(s² + 2 s + 0.5) = s³ + 102 s² + 200.5 s + 50."""
FAST_POLE_STEP = 0.5
"""The largest fast pole × control step the default design allows: a safety margin (the
sampled loop is stable up to about 1.9), checked on the training family (docs/beyond.md)."""
NOISY_JERK_FILTER = 0.3
"""s: the time constant of the low-pass on the leader's broadcast acceleration before the
slip-sensitive law differences it, when the scenario's sensors are noisy (``jerk_filter=None``);
without noise the raw broadcast is differenced, as paper B does."""
MAX_CONTROL_STEP = 0.5
"""s: the slowest control step the default design serves (its slow poles go unstable near
0.76 s)."""


def rate_matched_gains(control_dt: float) -> tuple[float, float, float]:
    """(k_p, k_v, k_i) of paper B's characteristic polynomial (s + a)(s² + 2 s + 0.5) with its
    fast pole a = min(100, 0.5 / control_dt) rad/s: paper B's own gains (50, 200.5, 102) at
    control rates of 200 Hz and above, a slower fast pole below. Under a zero-order hold the
    paper's gains leave the sampled loop UNSTABLE above a 19.6 ms control step (a triple
    integrator's discrete closed loop; docs/controllers.md, "lpsi_slip at 50 Hz")."""
    if not 0 < control_dt <= MAX_CONTROL_STEP:
        raise ValueError(
            f"lpsi_slip: control_dt = {control_dt!r} is outside the allowed range "
            f"(0, {MAX_CONTROL_STEP}] s (paper B's slow poles, -0.29 and -1.71 rad/s, are not "
            "rate-limited; give explicit gains for a slower control loop)"
        )
    a = min(PAPER_FAST_POLE, FAST_POLE_STEP / control_dt)
    return 0.5 * a, 2.0 * a + 0.5, a + 2.0


class LPsiSlip(_LPsiDynamic):
    """Slip-sensitive third-order l-ψ law on the slip model (paper B example 4).

    ``gains`` = (k_p, k_v, k_i); None (the default) takes :func:`rate_matched_gains` of the
    control step: paper B's own gains at 200 Hz and above (its 1 kHz experiments unchanged).
    ``jerk_filter`` (s): the time constant T_f of the first-order low-pass through which the
    leader's broadcast acceleration is differenced into its jerk (0: the raw difference); None
    (the default): 0 with exact sensors, :data:`NOISY_JERK_FILTER` when the scenario's sensors
    are noisy (``FormationView.noisy_sensors``)."""

    name = "lpsi_slip"
    description = "l-psi input-output linearisation, third order, slip model with known mu"
    plants = ("slip",)
    requires = {"model": "slip", "mu": True}
    paired_leader = "leader_slip"  # paper B's B4

    def __init__(
        self,
        gains: tuple[float, float, float] | None = None,
        traction_damping: float = 0.05,
        min_distance: float = 0.2,
        jerk_filter: float | None = None,
    ) -> None:
        super().__init__(min_distance)
        _check_positive(self.name, traction_damping=traction_damping)
        if jerk_filter is not None and not (np.isfinite(jerk_filter) and jerk_filter >= 0):
            raise ValueError(
                f"{self.name}.jerk_filter = {jerk_filter!r} is outside the allowed range "
                "[0, inf) s (or None)"
            )
        self.jerk_filter = jerk_filter
        if gains is not None:
            if len(gains) != 3:
                raise ValueError(f"{self.name}.gains = {gains!r} must be (k_p, k_v, k_i) or None")
            kp, kv, ki = gains
            _check_positive(self.name, kp=kp, kv=kv, ki=ki)
            gains = (float(kp), float(kv), float(ki))
        self._given_gains = gains
        self.gains = gains  # None until the control step is known (rate_matched_gains)
        self.traction_damping = traction_damping
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self._rows: tuple | None = None  # (robot, traction, their parameter arrays)
        self._switching = np.zeros(4)  # the robust outer loop's (K_l, K_ψ, φ_l, φ_ψ); off
        self._sliding = np.zeros((0, 0, 5))

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        super().reset(view, mask)
        current = (view.look_ahead_acceleration.copy(), view.turn_acceleration.copy())
        shape = (view.batch_size, view.num_followers, 5)
        if self._previous is None or mask is None or self._previous[0].shape != current[0].shape:
            self._previous = current
            self._sliding = np.zeros(shape)
            return
        index = masked_index(view.batch_size, mask)
        self._previous[0][index] = current[0][index]
        self._previous[1][index] = current[1][index]
        self._sliding[index] = 0.0

    def _motion(self, view: FormationView) -> np.ndarray:
        """The motion buffer the law reads (the measured one with the told μ; see
        LPsiSlipEstimated)."""
        return told_motion(view)

    def act(self, view: FormationView) -> np.ndarray:
        """The torques of z⃛ = −k_i z̈ − k_v ż − k_p e on the slip model, compiled
        (baselines/lpsi_compiled.py: the leader's jerk from consecutive broadcasts, zero on the
        first step; the numpy form is the reference in tests/test_lpsi_compiled.py)."""
        if self._previous is None or self._previous[0].shape != view.look_ahead.shape:
            self.reset(view)
        if self._given_gains is None:
            self.gains = rate_matched_gains(view.control_dt)
        if (
            self._rows is None
            or self._rows[0] is not view.robot
            or self._rows[1] is not (view.traction)
        ):
            rows = models.model_row(view.robot), models.traction_row(view.traction)
            self._rows = (view.robot, view.traction, *rows)
        return lpsi_compiled.slip_torques(
            self._motion(view), view.errors, view.parents, view.desired_distance,
            view.desired_bearing, self._rows[2], self._rows[3], np.asarray(self.gains, float),
            float(self.traction_damping), float(self.min_distance), float(view.control_dt),
            self._previous[0], self._previous[1], self._switching, self._sliding,
            self._jerk_alpha(view),
        )  # fmt: skip

    def fused_law(self, view: FormationView, slots: np.ndarray) -> Any:
        """This law for the env's fused step, driving the followers ``slots`` (0-based), with
        this policy's own state arrays (the robust outer loop's switching gains and sliding
        state too): ``baselines.fused_step.TeammateLaw``; None for the variants fed by the
        estimator (``lpsi_slip_estimated``, ``lpsi_slip_robust(estimated=True)``: its noise is
        drawn in numpy) and subclasses, which run their own ``act``."""
        from baselines import fused_step

        if type(self) not in (LPsiSlip, LPsiSlipRobust) or getattr(self, "estimated", False):
            return None
        if self._previous is None or self._previous[0].shape != view.look_ahead.shape:
            self.reset(view)
        gains = rate_matched_gains(view.control_dt) if self._given_gains is None else self.gains
        self.gains = gains  # as act leaves it
        law = np.array([*gains, self.traction_damping, self.min_distance, view.control_dt,
                        self._jerk_alpha(view)], dtype=float)  # fmt: skip
        return fused_step.TeammateLaw(
            fused_step.LPSI_SLIP, np.array(slots, dtype=np.int64), models.model_row(view.robot),
            law, models.traction_row(view.traction), self._previous[0], self._previous[1],
            self._switching, self._sliding,
        )  # fmt: skip

    def _jerk_alpha(self, view: FormationView) -> float:
        """T/(T_f + T): the gain of the low-pass on the leader's broadcast (1: none)."""
        time_constant = self.jerk_filter
        if time_constant is None:
            time_constant = NOISY_JERK_FILTER if view.noisy_sensors else 0.0
        return 1.0 if time_constant == 0.0 else view.control_dt / (time_constant + view.control_dt)


class LPsiSlipEstimated(LPsiSlip):
    """The slip-sensitive law fed by the online estimator (formation_env.estimation) instead of
    the truth: its own velocity (hence slip ratios and slip angle) and μ come from wheel
    encoders, an IMU and a ground-speed sensor; the leader's broadcast is unchanged."""

    name = "lpsi_slip_estimated"
    description = "l-psi input-output linearisation, third order, slip and mu estimated online"
    stochastic = True  # its estimator draws the sensors' noise
    requires = {"model": "slip"}

    def __init__(
        self,
        gains: tuple[float, float, float] | None = None,
        traction_damping: float = 0.05,
        min_distance: float = 0.2,
        sensors: estimation.Sensors | dict | None = None,
        settings: estimation.EstimatorSettings | dict | None = None,
        seed: int | None = 0,
        jerk_filter: float | None = None,
    ) -> None:
        super().__init__(gains, traction_damping, min_distance, jerk_filter)
        if isinstance(sensors, dict):
            sensors = estimation.Sensors(**sensors)
        if isinstance(settings, dict):
            settings = estimation.EstimatorSettings(**settings)
        self.estimator = estimation.SlipEstimator(sensors, settings, seed)

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        super().reset(view, mask)
        self.estimator.reset(view, mask)

    def _motion(self, view: FormationView) -> np.ndarray:
        return estimation.estimated_motion(view, self.estimator.update(view))


class LPsiSlipRobust(LPsiSlipEstimated):
    """The slip-sensitive law with paper A's integral sliding surface as an outer loop:
    ν = ν_nominal − K sat(σ/φ) on the l-ψ errors (docs/sliding_mode.md), compensating a
    mismatched model. ``estimated=False`` gives it the true slip and μ (as ``lpsi_slip``)."""

    name = "lpsi_slip_robust"
    description = "l-psi slip-sensitive law with an integral sliding-mode outer loop"

    def __init__(
        self,
        gains: tuple[float, float, float] | None = None,
        switching_gain: tuple[float, float] = (20.0, 20.0),
        boundary_layer: tuple[float, float] = (1.0, 1.0),
        estimated: bool = False,
        traction_damping: float = 0.05,
        min_distance: float = 0.2,
        sensors: estimation.Sensors | dict | None = None,
        settings: estimation.EstimatorSettings | dict | None = None,
        seed: int | None = 0,
        jerk_filter: float | None = None,
    ) -> None:
        super().__init__(gains, traction_damping, min_distance, sensors, settings, seed,
                         jerk_filter)  # fmt: skip
        for name, pair in (("switching_gain", switching_gain), ("boundary_layer", boundary_layer)):
            if len(pair) != 2:
                raise ValueError(f"{self.name}.{name} = {pair!r} must be a pair (l, psi)")
        k_l, k_b = switching_gain
        phi_l, phi_b = boundary_layer
        _check_positive(self.name, switching_gain_l=k_l, switching_gain_psi=k_b,
                        boundary_layer_l=phi_l, boundary_layer_psi=phi_b)  # fmt: skip
        self._switching = np.array([k_l, k_b, phi_l, phi_b], dtype=float)
        self._estimated = bool(estimated)
        self.requires = {"model": "slip"} if estimated else {"model": "slip", "mu": True}

    @property
    def estimated(self) -> bool:
        """Whether the law is fed by the estimator, fixed at construction (what it requires
        and whether the env's fused step can run it follow from it)."""
        return self._estimated

    def _motion(self, view: FormationView) -> np.ndarray:
        return super()._motion(view) if self._estimated else told_motion(view)
