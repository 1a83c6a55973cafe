"""The noisy measurement and the command delay of a scenario (formation_env.sensor_noise), at
run time: what every policy of a run reads and how late its commands act.

:class:`Sensing` measures a :class:`~formation_env.sim.BatchSim` as its robots' sensors would
(its own seeded generator); :class:`DelayLine` holds commands back a fixed number of control
steps. The env's episodes (formation_env.episode) and the baselines' rollouts
(baselines.rollout) both use them, so a scenario's noise and delay mean the same everywhere.
"""

from __future__ import annotations

import math

import numpy as np

from formation_env import measure
from formation_env.observe import FormationView, measured_view, measurement_buffers
from formation_env.sensor_noise import SensorNoise
from formation_env.sim import BatchSim

SENSOR_STREAM = 0x5E4501
"""Entropy word that separates the sensors' noise from the simulator's draws of one seed."""


def sensor_seed(seed: int) -> np.random.SeedSequence:
    """The seed of the sensors' noise for episodes drawn by ``BatchSim(seed=seed)``."""
    return np.random.SeedSequence([int(seed), SENSOR_STREAM])


class Sensing:
    """The view of a simulator as its robots measure it, under ``noise``."""

    def __init__(self, sim: BatchSim, noise: SensorNoise, seed=None) -> None:
        self.sim, self.noise = sim, noise
        self._state_std = noise.state_std(sim.plant)
        robot, dt = sim.scenario.robot, sim.scenario.sim.control_dt
        # the turn acceleration: the difference of two turn-rate readings over the control step
        turn_rate_std = {
            "slip": noise.gyro,  # the gyro
            "rigid": robot.wheel_radius * noise.encoder / (math.sqrt(2.0) * robot.half_axle),
            "kinematic": 0.0,  # the turn rate is the (known) command
        }[sim.plant]
        self._turn_std = math.sqrt(2.0) * turn_rate_std / dt
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # the last view's buffers
        self.seed(seed)

    def seed(self, seed) -> None:
        """Restart the noise from ``seed`` (an int, None or a SeedSequence): one stream for the
        steps, another for the formations a partial reset starts (so that a reset of some
        formations never shifts the others' noise)."""
        sequence = (
            seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        )
        steps, resets = sequence.spawn(2)
        self.rng, self._reset_rng = np.random.default_rng(steps), np.random.default_rng(resets)

    def view(
        self, true_motion: np.ndarray | None = None, rows: np.ndarray | None = None
    ) -> FormationView:
        """A fresh view with this step's errors drawn. ``true_motion``: the true measurement
        of the current state, when the caller already has it (its accelerations are used).
        ``rows``: only these formations were just reset (the others keep the last view's
        measurement of the same instant, and their noise stream is not touched)."""
        partial = rows is not None and self._last is not None
        motion, errors = self._measure(true_motion, self._reset_rng if partial else self.rng)
        if partial:
            last_motion, last_errors = self._last
            last_motion, last_errors = last_motion.copy(), last_errors.copy()
            last_motion[rows], last_errors[rows] = motion[rows], errors[rows]
            motion, errors = last_motion, last_errors
        self._last = motion, errors
        return measured_view(self.sim, motion, errors)

    def _measure(self, true_motion, rng) -> tuple[np.ndarray, np.ndarray]:
        sim = self.sim
        arrays = sim.arrays
        if true_motion is None:
            true_motion, true_errors = measurement_buffers(sim)
            measure.measure(arrays, true_motion, true_errors)
        state = arrays.state + rng.normal(0.0, 1.0, arrays.state.shape) * self._state_std
        state.setflags(write=False)  # as the live arrays: the same compiled variant
        motion, errors = measurement_buffers(sim)
        measure.measure(arrays._replace(state=state), motion, errors)
        # the IMU reads the true accelerations with its own errors
        acc = slice(measure.LOOK_AHEAD_ACCELERATION, measure.LOOK_AHEAD_ACCELERATION + 2)
        motion[..., acc] = true_motion[..., acc] + rng.normal(
            0.0, self.noise.accelerometer, motion[..., acc].shape
        )
        turn = measure.TURN_ACCELERATION
        motion[..., turn] = true_motion[..., turn] + rng.normal(
            0.0, self._turn_std, motion[..., turn].shape
        )
        return motion, errors


class DelayLine:
    """Commands (B, ...) held back ``steps`` control steps; a formation just reset starts with
    its line filled by its first command."""

    def __init__(self, steps: int, shape: tuple[int, ...]) -> None:
        self.steps = steps
        self._line = np.zeros((steps + 1, *shape))
        self._fresh = np.ones(shape[0], dtype=bool)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Formations (all, or where ``mask`` is True) start a new episode."""
        self._fresh[slice(None) if mask is None else np.asarray(mask, dtype=bool)] = True

    def push(self, commands: np.ndarray) -> np.ndarray:
        """This step's commands in; the commands of ``steps`` steps ago out."""
        if self.steps == 0:
            return commands
        self._line[:, self._fresh] = commands[self._fresh]
        self._fresh[:] = False
        self._line = np.roll(self._line, -1, axis=0)
        self._line[-1] = commands
        return self._line[0]
