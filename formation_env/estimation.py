"""Online slip and friction estimation from what a real robot measures (docs/estimation.md).

Each robot carries wheel encoders (ω1, ω2), an IMU (yaw rate φ̇ and the body-frame specific
force at its centre of mass) and, optionally, a ground-speed sensor (optical flow or GNSS
Doppler: the body-frame velocity of its centre of mass); its heading comes from localisation.
Every control step, per robot:

1. **Velocity** — a Kalman filter per world axis: the world velocity V of Pc is predicted by the
   trapezoidal integral of the IMU's acceleration rotated into the world frame, and corrected
   by the ground-speed sensor (without one, the prediction alone: dead reckoning that drifts).
2. **Slip** — from V̂ in the body frame (v̂_x, v̂_y), the encoders and the gyro:
   sr_i = (r ω_i − v_i)/max(|v_i|, v_ε) with v_{1,2} = v̂_x ± b φ̇, and the slip angle
   atan2(v̂_y − d φ̇, max(|v̂_x|, v_ε)), as the slip model defines them.
3. **Friction peak μ** — recursive least squares with forgetting on the traction curve: the
   slip model's forces are μ times known functions of the slip, so the IMU's specific force
   is linear in μ (the mass cancels):
   a_x = μ (g/2) (f(sr_1) + f(sr_2)),   a_y = −μ g f(sa),   f = the magic formula with D = 1.
   (Rajamani et al. 2012 estimate μ by RLS on the same kind of regression; Gustafsson 1997 the
   slope of the force–slip curve.) The covariance is bounded so that coasting (no force, no
   information) does not wind it up, and μ̂ is kept in [``mu_min``, ``mu_max``].

Sensor noise is Gaussian, drawn from the estimator's own seeded generator.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from formation_env import measure
from formation_env.dynamics.traction import make_pacejka
from formation_env.field_types import ScenarioError, coerce_fields
from formation_env.params import GRAVITY, RobotParams, TractionParams

_shape_function = njit(cache=True, inline="always")(make_pacejka(math.atan, math.sin))


@njit(cache=True, inline="always")
def _shape_slope(slip, stiffness, shape, curvature):
    """df/dS of the magic formula with D = 1 (formation_env.dynamics.traction.pacejka_slope)."""
    bs = stiffness * slip
    phi = bs + curvature * (math.atan(bs) - bs)
    dphi = stiffness * (1.0 - curvature + curvature / (1.0 + bs * bs))
    return shape * math.cos(shape * math.atan(phi)) / (1.0 + phi * phi) * dphi


# Channels of the estimate buffer (B, R, ESTIMATE_CHANNELS).
FORWARD_VELOCITY, LATERAL_VELOCITY, SLIP_RIGHT, SLIP_LEFT, SLIP_ANGLE, MU = range(6)
VELOCITY_X, VELOCITY_Y = 6, 7  # the world-frame velocity estimate of Pc
ENCODER_RIGHT, ENCODER_LEFT, GYRO = 8, 9, 10  # this step's (noisy) readings
ESTIMATE_CHANNELS = 11
# Columns of the filter state (B, R, STATE_CHANNELS).
_VX, _VY, _P_VELOCITY, _AX, _AY, _MU, _P_MU, _STARTED = range(8)
STATE_CHANNELS = 8
# Columns of the noise draw (B, R, NOISE_CHANNELS): encoders, gyro, accelerometer, ground speed.
NOISE_CHANNELS = 7


@dataclass(frozen=True)
class Sensors:
    """The robots' sensors: standard deviations of their Gaussian noise, and whether a
    ground-speed sensor is fitted. Defaults: exact encoders and IMU, and an optical-flow
    ground-speed sensor with 0.02 m/s of noise."""

    encoder_noise: float = 0.0
    """rad/s, on each wheel speed."""
    gyro_noise: float = 0.0
    """rad/s, on the yaw rate."""
    accelerometer_noise: float = 0.0
    """m/s², on each body axis of the specific force."""
    ground_speed: bool = True
    """A ground-speed sensor (body-frame velocity of Pc) is fitted."""
    ground_speed_noise: float = 0.02
    """m/s, on each body axis of the measured ground speed."""

    def __post_init__(self) -> None:
        coerce_fields(self, "Sensors")
        for name in ("encoder_noise", "gyro_noise", "accelerometer_noise", "ground_speed_noise"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1e3:
                raise ScenarioError("Sensors", name, value, "[0, 1000]", range_=True)

    @property
    def noise(self) -> np.ndarray:
        """(encoder, gyro, accelerometer, ground speed) standard deviations."""
        ground = self.ground_speed_noise if self.ground_speed else 0.0
        values = (self.encoder_noise, self.gyro_noise, self.accelerometer_noise, ground)
        return np.array(values, dtype=float)


@dataclass(frozen=True)
class EstimatorSettings:
    """Tuning of :class:`SlipEstimator` (see the module doc)."""

    memory: float = 0.7
    """s: the RLS's memory τ; its forgetting factor per control step T is exp(−T/τ), the same
    memory at every control rate."""
    acceleration_uncertainty: float = 0.05
    """m/s²: how far the trapezoidal integral of the IMU may be from the true acceleration
    within a control step (the velocity filter's process noise, with the IMU's own noise)."""
    mu_prior: float = 0.5
    """μ̂ before any information."""
    mu_min: float = 0.02
    mu_max: float = 3.0
    mu_covariance_max: float = 0.1
    """Upper bound of the μ̂ variance (no wind-up while coasting)."""
    force_noise_floor: float = 0.05
    """m/s²: the smallest specific-force noise the RLS assumes (weights of its two equations)."""
    excitation: float = 3.0
    """An equation updates μ̂ only where both its regressor and its reading exceed this many
    standard deviations of their noise (slip and force known to differ from zero: an
    excitation gate; otherwise the errors in the slip estimate bias μ̂ toward zero)."""

    def __post_init__(self) -> None:
        coerce_fields(self, "EstimatorSettings")
        checks = {
            "memory": (1e-3, 1e6), "acceleration_uncertainty": (0.0, 1e3),
            "mu_prior": (1e-3, 1e3), "mu_min": (0.0, 1e3), "mu_max": (1e-3, 1e6),
            "mu_covariance_max": (1e-9, 1e6), "force_noise_floor": (1e-9, 1e3),
            "excitation": (0.0, 1e3),
        }  # fmt: skip
        for name, (low, high) in checks.items():
            value = getattr(self, name)
            if not low <= value <= high:
                raise ScenarioError(
                    "EstimatorSettings", name, value, f"[{low:g}, {high:g}]", range_=True
                )
        if not self.mu_min < self.mu_prior < self.mu_max:
            raise ScenarioError(
                "EstimatorSettings", "mu_prior", self.mu_prior,
                f"(mu_min, mu_max) = ({self.mu_min:g}, {self.mu_max:g})", range_=True,
            )  # fmt: skip

    def row(self) -> np.ndarray:
        return np.array([self.memory, self.acceleration_uncertainty, self.mu_prior,
                         self.mu_min, self.mu_max, self.mu_covariance_max,
                         self.force_noise_floor, self.excitation])  # fmt: skip


def geometry_row(robot: RobotParams, traction: TractionParams) -> np.ndarray:
    """(r, b, d, L, B, C, E, v_ε): what the estimator knows of the robot and the tyres."""
    return np.array([robot.wheel_radius, robot.half_axle, robot.com_offset, robot.look_ahead,
                     traction.stiffness, traction.shape, traction.curvature,
                     traction.velocity_epsilon])  # fmt: skip


@njit(cache=True)
def estimate(motion, noise, sigma, geometry, settings, dt, state, out, first_robot):
    """One control step of the estimator for robots ``first_robot``.. of every formation:
    reads the true motion (B, R, channels) and this step's standard-normal draws ``noise``
    (B, R, NOISE_CHANNELS) scaled by ``sigma`` (encoder, gyro, accelerometer, ground speed;
    ground speed 0 with ``sigma[3] < 0``: no sensor), updates ``state`` (B, R, STATE_CHANNELS)
    in place and writes ``out`` (B, R, ESTIMATE_CHANNELS)."""
    r_w, b_half, d, L = geometry[0], geometry[1], geometry[2], geometry[3]
    stiff, shape, curv, v_eps = geometry[4], geometry[5], geometry[6], geometry[7]
    forget, accel_unc, mu_prior = math.exp(-dt / settings[0]), settings[1], settings[2]
    mu_min, mu_max, p_max, floor = settings[3], settings[4], settings[5], settings[6]
    excitation = settings[7]
    has_ground = sigma[3] >= 0.0
    force_sigma = max(sigma[2], floor)
    for b in range(motion.shape[0]):
        for j in range(first_robot, motion.shape[1]):
            m, z, s = motion[b, j], noise[b, j], state[b, j]
            phi = m[measure.HEADING]
            c, sn = math.cos(phi), math.sin(phi)
            enc1 = m[measure.WHEEL_SPEEDS] + sigma[0] * z[0]
            enc2 = m[measure.WHEEL_SPEEDS + 1] + sigma[0] * z[1]
            gyro = m[measure.TURN_RATE] + sigma[1] * z[2]
            w_true = m[measure.TURN_RATE]
            # true acceleration of Pc from the look-ahead point's: P = Pc + L u
            acc = measure.LOOK_AHEAD_ACCELERATION
            alpha = m[measure.TURN_ACCELERATION]
            ax_w = m[acc] + L * alpha * sn + L * w_true * w_true * c
            ay_w = m[acc + 1] - L * alpha * c + L * w_true * w_true * sn
            ax_b = c * ax_w + sn * ay_w + sigma[2] * z[3]  # the IMU's body-frame reading
            ay_b = -sn * ax_w + c * ay_w + sigma[2] * z[4]
            ax_m, ay_m = c * ax_b - sn * ay_b, sn * ax_b + c * ay_b  # back in the world frame
            vx_true, vy_true = m[measure.VELOCITY], m[measure.VELOCITY + 1]
            gx_b = c * vx_true + sn * vy_true
            gy_b = -sn * vx_true + c * vy_true
            if has_ground:
                gx_b += sigma[3] * z[5]
                gy_b += sigma[3] * z[6]
            gx, gy = c * gx_b - sn * gy_b, sn * gx_b + c * gy_b
            if s[_STARTED] == 0.0:  # the first reading: the ground sensor, else rolling wheels
                if has_ground:
                    s[_VX], s[_VY], s[_P_VELOCITY] = gx, gy, max(sigma[3] ** 2, 1e-12)
                else:
                    v0 = 0.5 * r_w * (enc1 + enc2)
                    s[_VX], s[_VY], s[_P_VELOCITY] = v0 * c, v0 * sn, 1e-12
                s[_AX], s[_AY] = ax_m, ay_m
                s[_MU], s[_P_MU], s[_STARTED] = mu_prior, p_max, 1.0
            else:
                s[_VX] += 0.5 * dt * (s[_AX] + ax_m)
                s[_VY] += 0.5 * dt * (s[_AY] + ay_m)
                s[_AX], s[_AY] = ax_m, ay_m
                s[_P_VELOCITY] += (dt * accel_unc) ** 2 + (dt * sigma[2]) ** 2
                if has_ground:
                    gain = s[_P_VELOCITY] / (s[_P_VELOCITY] + max(sigma[3] ** 2, 1e-12))
                    s[_VX] += gain * (gx - s[_VX])
                    s[_VY] += gain * (gy - s[_VY])
                    s[_P_VELOCITY] *= 1.0 - gain
            vx_b = c * s[_VX] + sn * s[_VY]
            vy_b = -sn * s[_VX] + c * s[_VY]
            v1, v2 = vx_b + b_half * gyro, vx_b - b_half * gyro
            sr1 = (r_w * enc1 - v1) / max(abs(v1), v_eps)
            sr2 = (r_w * enc2 - v2) / max(abs(v2), v_eps)
            sa = math.atan2(vy_b - d * gyro, max(abs(vx_b), v_eps))
            # RLS on μ: two scalar equations, each weighted by its error's variance: the
            # specific-force noise plus the regressor's, μ̂² (h' σ_slip)² (errors in the
            # variables: at small slip the curve is steep and the slip estimate's noise
            # would otherwise bias μ̂ toward zero)
            speed_var = s[_P_VELOCITY] + (r_w * sigma[0]) ** 2 + (b_half * sigma[1]) ** 2
            sd1 = math.sqrt(speed_var) / max(abs(v1), v_eps)
            sd2 = math.sqrt(speed_var) / max(abs(v2), v_eps)
            sd_angle = math.sqrt(s[_P_VELOCITY] + (d * sigma[1]) ** 2) / max(abs(vx_b), v_eps)
            regressors = (
                0.5 * GRAVITY * (_shape_function(sr1, stiff, shape, curv, 1.0)
                                 + _shape_function(sr2, stiff, shape, curv, 1.0)),
                -GRAVITY * _shape_function(sa, stiff, shape, curv, 1.0),
            )  # fmt: skip
            spreads = (
                0.5 * GRAVITY * (abs(_shape_slope(sr1, stiff, shape, curv)) * sd1
                                 + abs(_shape_slope(sr2, stiff, shape, curv)) * sd2),
                GRAVITY * abs(_shape_slope(sa, stiff, shape, curv)) * sd_angle,
            )  # fmt: skip
            readings = (ax_b, ay_b)
            p = s[_P_MU] / forget
            mu = s[_MU]
            scale = max(mu, mu_prior)  # not μ̂ alone: a small μ̂ must not trust itself more
            for i in range(2):
                if abs(regressors[i]) < excitation * spreads[i] or (
                    abs(readings[i]) < excitation * force_sigma
                ):
                    continue  # slip or force not known to differ from zero: no information
                weight = math.sqrt(force_sigma**2 + (scale * spreads[i]) ** 2)
                h, y = regressors[i] / weight, readings[i] / weight
                gain = p * h / (1.0 + h * p * h)
                mu += gain * (y - h * mu)
                p -= gain * h * p
            s[_MU] = min(max(mu, mu_min), mu_max)
            s[_P_MU] = min(p, p_max)
            o = out[b, j]
            o[FORWARD_VELOCITY], o[LATERAL_VELOCITY] = vx_b, vy_b
            o[SLIP_RIGHT], o[SLIP_LEFT], o[SLIP_ANGLE], o[MU] = sr1, sr2, sa, s[_MU]
            o[VELOCITY_X], o[VELOCITY_Y] = s[_VX], s[_VY]
            o[ENCODER_RIGHT], o[ENCODER_LEFT], o[GYRO] = enc1, enc2, gyro


class SlipEstimator:
    """Batched online estimator of each follower's velocity, slip ratios, slip angle and μ
    (see the module doc). ``update(view)`` once per control step returns the estimate buffer
    (B, R, ESTIMATE_CHANNELS; the leader's row is not estimated and stays zero)."""

    def __init__(
        self,
        sensors: Sensors | None = None,
        settings: EstimatorSettings | None = None,
        seed: int | None = 0,
    ) -> None:
        self.sensors = Sensors() if sensors is None else sensors
        self.settings = EstimatorSettings() if settings is None else settings
        self.seed = seed
        self._sigma = self.sensors.noise
        if not self.sensors.ground_speed:
            self._sigma[3] = -1.0
        self._settings_row = self.settings.row()
        self._rng = np.random.default_rng(seed)
        self.state: np.ndarray | None = None
        self.estimates: np.ndarray | None = None
        self._geometry: tuple | None = None

    def reseed(self, seed) -> None:
        """Restart the sensors' noise from ``seed`` (an int or a SeedSequence)."""
        self._rng = np.random.default_rng(seed)

    def update_rows(self, view, rows: np.ndarray) -> np.ndarray:
        """:meth:`update` for the formations ``rows`` only (the others keep their state and
        estimates: they have already been updated at this instant)."""
        if self.state is None:
            return self.update(view)
        fresh = copy.deepcopy(self)
        fresh.update(view)
        self.state[rows] = fresh.state[rows]
        self.estimates[rows] = fresh.estimates[rows]
        return self.estimates  # its own noise stream untouched: the others' draws do not shift

    def reset(self, view, mask: np.ndarray | None = None) -> None:
        """Forget the formations in ``mask`` (all by default). The noise generator is seeded once,
        at construction: every episode meets a new draw."""
        shape = (view.batch_size, view.motion.shape[1])
        if mask is None or self.state is None or self.state.shape[:2] != shape:
            self.state = np.zeros((*shape, STATE_CHANNELS))
            self.estimates = np.zeros((*shape, ESTIMATE_CHANNELS))
            return
        self.state[np.asarray(mask, dtype=bool)] = 0.0

    def update(self, view) -> np.ndarray:
        """Read this step's sensors (the true motion of ``view`` plus noise) and return the
        updated estimates (B, R, ESTIMATE_CHANNELS)."""
        if self.state is None or self.state.shape[:2] != view.motion.shape[:2]:
            self.reset(view)
        key = (view.robot, view.traction)
        if (
            self._geometry is None
            or self._geometry[0] is not key[0]
            or (self._geometry[1] is not key[1])
        ):
            self._geometry = (*key, geometry_row(*key))
        noise = self._rng.standard_normal((*view.motion.shape[:2], NOISE_CHANNELS))
        estimate(
            view.motion, noise, self._sigma, self._geometry[2], self._settings_row,
            float(view.control_dt), self.state, self.estimates, 1,
        )  # fmt: skip
        return self.estimates


@njit(cache=True)
def _substitute(motion, estimates, look_ahead, first_robot, out):
    out[:] = motion
    for b in range(motion.shape[0]):
        for j in range(first_robot, motion.shape[1]):
            e, o = estimates[b, j], out[b, j]
            phi = motion[b, j, measure.HEADING]
            c, sn = math.cos(phi), math.sin(phi)
            w = e[GYRO]
            o[measure.VELOCITY], o[measure.VELOCITY + 1] = e[VELOCITY_X], e[VELOCITY_Y]
            o[measure.TURN_RATE] = w
            o[measure.FORWARD_SPEED] = e[FORWARD_VELOCITY]
            o[measure.WHEEL_SPEEDS], o[measure.WHEEL_SPEEDS + 1] = e[ENCODER_RIGHT], e[ENCODER_LEFT]
            o[measure.LOOK_AHEAD_VELOCITY] = e[VELOCITY_X] - look_ahead * w * sn
            o[measure.LOOK_AHEAD_VELOCITY + 1] = e[VELOCITY_Y] + look_ahead * w * c
            o[measure.MU] = e[MU]


def estimated_motion(view, estimates: np.ndarray) -> np.ndarray:
    """A copy of the view's motion buffer in which every follower's velocity, turn rate, forward
    speed, wheel speeds, look-ahead velocity and μ are the estimator's (``estimates`` from
    :meth:`SlipEstimator.update`): what a law fed by the estimator reads. The leader's row (its
    broadcast) and the poses are kept."""
    out = np.empty_like(view.motion)
    _substitute(view.motion, estimates, float(view.robot.look_ahead), 1, out)
    return out
