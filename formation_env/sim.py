"""BatchSim: a batch of formations advanced together by the compiled kernel.

State arrays are shaped (batch, robot, field), robot 0 the leader. ``step`` validates the
actions, samples μ under each robot, and makes ONE compiled call for all robots of all
formations through all physics substeps of the control step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from formation_env import geometry, geometry_compiled
from formation_env.compiled_call import FixedTypes
from formation_env.dynamics import kernel
from formation_env.dynamics.quantities import (
    Kinematics,
    kinematics,
    look_ahead_offset,
    rolling_state,
)
from formation_env.params import INERTIA, MASS, WHEEL_INERTIA, pack
from formation_env.scenario import Scenario


class SimArrays(NamedTuple):
    """What the compiled measurement and step outcome read of a :class:`BatchSim`: read-only
    views of its live arrays (they follow every step and reset), one bundle instead of a dozen
    positional arguments. Shapes: B formations, R robots."""

    plant: int  # kernel.KINEMATIC, RIGID or SLIP
    state: np.ndarray  # (B, R, kernel.STATE_WIDTH) full plant states, the first n used
    last_action: np.ndarray  # (B, R, 2) the last actions after clipping
    applied_torque: np.ndarray  # (B, R, 2) N·m, mean over the last control step
    mu: np.ndarray  # (B, R) friction coefficient under each robot
    params: np.ndarray  # (B, R, NUM_PARAMS) packed robot parameters
    parents: np.ndarray  # (R,) direct leader of each robot, −1 for the leader
    desired_distance: np.ndarray  # (F,) l_d, m
    desired_bearing: np.ndarray  # (F,) ψ_d, rad
    diverged: np.ndarray  # (B,) bool
    steps: np.ndarray  # (B,) int64 control steps since each formation's reset


@njit(cache=True)
def _record(actions, bounds, last_action, steps, control_dt, time):
    """After a control step: the actions clipped to each robot's ``bounds`` (R, 2) into
    ``last_action``, every formation's step count + 1, its time (steps × ``control_dt``:
    exact multiples, no drift over long runs) into ``time``."""
    for b in range(actions.shape[0]):
        for r in range(actions.shape[1]):
            for c in range(2):
                bound = bounds[r, c]
                last_action[b, r, c] = min(max(actions[b, r, c], -bound), bound)
        steps[b] += 1
        time[b] = steps[b] * control_dt


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.setflags(write=False)
    return view


def draw_ice(rng: np.random.Generator, spec: Any, n: int) -> np.ndarray:
    """(n, spec.count[1], 4) ice discs (x, y, radius, μ); unused slots have radius 0."""
    slots = spec.count[1]
    count = rng.integers(spec.count[0], spec.count[1] + 1, size=n)
    x0, x1, y0, y1 = spec.region
    discs = np.stack([rng.uniform(x0, x1, (n, slots)), rng.uniform(y0, y1, (n, slots)),
                      rng.uniform(*spec.radius, (n, slots)), rng.uniform(*spec.mu, (n, slots))],
                     axis=-1)  # fmt: skip
    discs[np.arange(slots)[None, :] >= count[:, None], 2] = 0.0
    return discs


def on_ice(points: np.ndarray, discs: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """μ (n, R) with every robot point (n, R, 2) inside a disc (n, P, 4) set to its μ (the last
    disc that contains it wins)."""
    for p in range(discs.shape[1]):
        disc = discs[:, None, p]  # (n, 1, 4)
        inside = (points[..., 0] - disc[..., 0]) ** 2 + (points[..., 1] - disc[..., 1]) ** 2
        inside = inside < disc[..., 2] ** 2
        mu = np.where(inside, disc[..., 3], mu)
    return mu


class BatchSim:
    """``batch_size`` copies of ``scenario``'s formation, stepped in lock-step.

    Attributes (read-only by convention; the arrays are live views):
        state: (B, R, n) plant states (n = 3 kinematic, 5 rigid, 8 slip), SI units.
        time: (B,) seconds since each formation's reset (``time``, ``leader_speed`` and
            ``path_index`` are read-only, replaced by new arrays when they change: views
            share them).
        steps: (B,) control steps since each formation's reset.
        diverged: (B,) True once a formation's state turned non-finite or absurd; its state is
            then frozen at the last healthy value until reset.
        mu: (B, R) friction coefficient under each robot, held over the current control step.
        params: (B, R, NUM_PARAMS) packed robot parameters (see :func:`formation_env.params.pack`).
        last_action: (B, R, 2) the actions of the last step, after clipping.
        applied_torque: (B, R, 2) wheel torques averaged over the last control step, N·m.
    """

    def __init__(
        self,
        scenario: Scenario,
        batch_size: int = 1,
        seed: int | None = None,
        action_types: str | Sequence[str] | None = None,
    ) -> None:
        if not isinstance(batch_size, int | np.integer) or not 1 <= batch_size <= 10_000_000:
            raise ValueError(f"BatchSim.batch_size = {batch_size!r} is outside [1, 10000000]")
        self.scenario = scenario
        self.batch_size = int(batch_size)
        self.num_robots = scenario.num_robots
        self.plant = scenario.plant
        self._plant_code = kernel.PLANTS[scenario.plant]
        self._size = kernel.STATE_SIZE[self._plant_code]
        self._modes = self._parse_action_types(action_types)
        robot = scenario.robot
        self._action_bounds = np.where(  # (R, 2): |τ| ≤ τ_max, or |v| ≤ v_max and |ω| ≤ ω_max
            (self._modes == kernel.TORQUE)[:, None],
            robot.torque_max,
            np.array([robot.speed_max, robot.turn_rate_max])[None, :],
        )
        shape = (self.batch_size, self.num_robots)
        self._full_state = np.zeros((*shape, kernel.STATE_WIDTH))
        self._integrals = np.zeros((*shape, 2))
        self.applied_torque = np.zeros((*shape, 2))
        self.last_action = np.zeros((*shape, 2))
        self.time = np.zeros(self.batch_size)
        self.steps = np.zeros(self.batch_size, dtype=np.int64)
        self.diverged = np.zeros(self.batch_size, dtype=bool)
        self.params = np.tile(
            pack(scenario.robot, scenario.traction, scenario.inner_loop), (*shape, 1)
        )
        self.base_mu = np.full(self.batch_size, scenario.friction.mu)
        self.leader_speed = np.full(self.batch_size, scenario.leader_speed)
        self.path_index = np.zeros(self.batch_size, dtype=np.int64)
        """(B,) which entry of the scenario's path family each formation's leader follows."""
        self.mu = np.full(shape, scenario.friction.mu)
        rand = scenario.randomization
        ice = rand.ice_patches if rand is not None else None
        ice_slots = ice.count[1] if ice is not None else 0
        self.ice_patches = np.zeros((self.batch_size, ice_slots, 4))
        """(B, P, 4) this episode's ice discs per formation: centre x, y (m), radius (m; 0: no
        disc in that slot), μ — drawn at reset from ``randomization.ice_patches``."""
        self._mu_varies = bool(scenario.friction.patches) or ice_slots > 0
        self._parents = np.asarray((-1, *scenario.parents), dtype=np.int64)
        self._desired_distance = np.asarray(scenario.desired_distance, dtype=float)
        self._desired_bearing = np.asarray(scenario.desired_bearing, dtype=float)
        for fixed in (self._parents, self._desired_distance, self._desired_bearing):
            fixed.setflags(write=False)  # shared by every FormationView
        self.rng = np.random.default_rng(seed)
        self.reset()
        self._arrays = SimArrays(
            self._plant_code,
            *(_read_only(a) for a in (self._full_state, self.last_action, self.applied_torque)),
            *(_read_only(a) for a in (self.mu, self.params)),
            self._parents,
            self._desired_distance,
            self._desired_bearing,
            _read_only(self.diverged),
            _read_only(self.steps),
        )
        # The compiled step's calls, with their arguments of fixed types (the live arrays,
        # replaced never, changed in place), called without numba's per-call re-typing
        # (formation_env/compiled_call.py): every call passes (B, R, 2) C-contiguous floats.
        sim, kinematic = scenario.sim, self._plant_code == kernel.KINEMATIC
        parallel = self.batch_size >= kernel.PARALLEL_MIN_BATCH
        if sim.fast_rhs:
            step = (
                kernel.control_step_fast_parallel if parallel else kernel.control_step_fast_serial
            )
        else:
            step = kernel.control_step_parallel if parallel else kernel.control_step_serial
            if self.batch_size * self.num_robots < kernel.WIDE_LANES:
                step = kernel.control_step_small  # the same bits, fewer stages compiled
        self._step_function = FixedTypes(step)
        self._kernel_arguments = (  # after (plant, state, actions)
            self._modes, self._integrals, self.applied_torque, self.params, self.mu,
            sim.control_dt if kinematic else sim.physics_dt, 1 if kinematic else sim.substeps,
            sim.integrator == "rk4", sim.divergence_position, sim.divergence_speed,
            self.diverged,
        )  # fmt: skip
        self._record, self._dt = FixedTypes(_record), sim.control_dt

    # --- configuration --------------------------------------------------------------------
    def _parse_action_types(self, action_types: str | Sequence[str] | None) -> np.ndarray:
        default = "unicycle" if self.plant == "kinematic" else "torque"
        names = action_types if action_types is not None else default
        if isinstance(names, str):
            names = [names] * self.num_robots
        names = list(names)
        if len(names) != self.num_robots:
            raise ValueError(
                f"BatchSim.action_types has {len(names)} entries; expected {self.num_robots} "
                "(one per robot, leader first) or a single name"
            )
        for name in names:
            if name not in kernel.ACTION_TYPES:
                raise ValueError(
                    f"BatchSim.action_types: {name!r} is not one of {list(kernel.ACTION_TYPES)}"
                )
            if self.plant == "kinematic" and name == "torque":
                raise ValueError(
                    "BatchSim.action_types: 'torque' needs a dynamic plant; the kinematic "
                    "unicycle takes only 'unicycle' commands"
                )
        return np.array([kernel.ACTION_TYPES[n] for n in names], dtype=np.int64)

    @property
    def action_types(self) -> tuple[str, ...]:
        names = {v: k for k, v in kernel.ACTION_TYPES.items()}
        return tuple(names[int(m)] for m in self._modes)

    @property
    def state(self) -> np.ndarray:
        """(B, R, n) view of the plant states."""
        return self._full_state[..., : self._size]

    # --- the public read surface (faces, laws and the compiled calls read only these) -------
    @property
    def arrays(self) -> SimArrays:
        """The bundle of live read-only arrays the compiled measurement reads."""
        return self._arrays

    @property
    def plant_code(self) -> int:
        """The plant's code in the compiled kernel (kernel.KINEMATIC, RIGID or SLIP)."""
        return self._plant_code

    @property
    def full_state(self) -> np.ndarray:
        """(B, R, kernel.STATE_WIDTH) read-only: the plant states padded to the kernel's width."""
        return self._arrays.state

    @property
    def parents(self) -> np.ndarray:
        """(R,) read-only: the direct leader of each robot, −1 for the leader."""
        return self._parents

    @property
    def desired_distance(self) -> np.ndarray:
        """(F,) read-only: l_d of every follower, m."""
        return self._desired_distance

    @property
    def desired_bearing(self) -> np.ndarray:
        """(F,) read-only: ψ_d of every follower, rad."""
        return self._desired_bearing

    @property
    def integrals(self) -> np.ndarray:
        """(B, R, 2) read-only: the inner wheel-speed PI loop's integrators."""
        return _read_only(self._integrals)

    @property
    def action_bounds(self) -> np.ndarray:
        """(R, 2): each robot's action bound (τ_max, τ_max) N·m or (v_max m/s, ω_max rad/s)."""
        return self._action_bounds.copy()

    # --- reset ----------------------------------------------------------------------------
    def reset(
        self,
        seed: int | None = None,
        mask: np.ndarray | None = None,
        options: dict | None = None,
        repeat: int | None = None,
    ) -> None:
        """Reset every formation, or those where ``mask`` (B,) is True (also accepted as
        ``options={"mask": ...}``, Gymnasium style). ``seed`` reseeds the simulator's generator
        first (the whole batch's draws then follow from it).

        ``repeat = E`` (a whole-batch reset only; E divides B) draws E episodes and gives every
        block of E formations the same ones: formation k + j·E starts as formation k, with its
        μ, ice, path, leader speed, masses and start. Several policies (or perturbations of one)
        then run on identical episodes in one batch — common random numbers, so that their
        difference carries none of the episodes' own spread (train/es.py)."""
        options = dict(options or {})
        unknown = sorted(set(options) - {"mask"})
        if unknown:
            raise ValueError(f"BatchSim.reset: unknown option(s) {unknown}; valid: ['mask']")
        mask = options.get("mask", mask)
        if repeat is not None:
            if mask is not None:
                raise ValueError("BatchSim.reset: repeat resets the whole batch; got a mask too")
            if not isinstance(repeat, int | np.integer) or not (
                1 <= repeat <= self.batch_size and self.batch_size % repeat == 0
            ):
                raise ValueError(
                    f"BatchSim.reset: repeat = {repeat!r} must be a positive integer dividing "
                    f"the batch size {self.batch_size}"
                )
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        if repeat is not None:
            index = np.arange(int(repeat))
        elif mask is None:
            index = np.arange(self.batch_size)
        else:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (self.batch_size,):
                raise ValueError(f"BatchSim.reset: mask shape {mask.shape} != ({self.batch_size},)")
            index = np.flatnonzero(mask)
        if index.size == 0:
            return
        # replaced, never modified in place: a FormationView shares them without a copy
        self.time, self.leader_speed = self.time.copy(), self.leader_speed.copy()
        self.path_index = self.path_index.copy()
        self._randomize(index)
        states, speeds = self._initial_states(index)
        if repeat is not None:
            states, speeds, index = self._repeat_draws(int(repeat), states, speeds)
        self._full_state[index] = 0.0
        self._full_state[index, :, : self._size] = states
        self._integrals[index] = 0.0
        self.applied_torque[index] = 0.0
        self.last_action[index] = 0.0
        if self.plant == "kinematic":  # its velocity is its command: start "moving" at speed
            self.last_action[index, :, 0] = speeds
        self.time[index] = 0.0
        self.steps[index] = 0
        self.diverged[index] = False
        self._update_mu(index)
        for shared in (self.time, self.leader_speed, self.path_index):
            shared.setflags(write=False)  # views and step infos share them

    def _randomize(self, index: np.ndarray) -> None:
        s = self.scenario
        nominal = pack(s.robot, s.traction, s.inner_loop)
        self.params[index] = nominal
        self.base_mu[index] = s.friction.mu
        self.leader_speed[index] = s.leader_speed
        self.path_index[index] = 0
        rand = s.randomization
        if rand is None:
            return
        n = index.size
        if rand.paths is not None and len(rand.paths) > 1:
            self.path_index[index] = self.rng.integers(0, len(rand.paths), size=n)
        if rand.mu_range is not None:
            self.base_mu[index] = self.rng.uniform(*rand.mu_range, size=n)
        if rand.leader_speed_range is not None:
            self.leader_speed[index] = self.rng.uniform(*rand.leader_speed_range, size=n)
        if rand.mass_scale is not None:
            scale = self.rng.uniform(1 - rand.mass_scale, 1 + rand.mass_scale, (n, self.num_robots))
            for field in (MASS, INERTIA, WHEEL_INERTIA):
                self.params[index, :, field] = nominal[field] * scale
        if rand.ice_patches is not None:
            self.ice_patches[index] = draw_ice(self.rng, rand.ice_patches, n)

    def _repeat_draws(
        self, repeat: int, states: np.ndarray, speeds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copy the draws of formations [0, repeat) to every later block of ``repeat``."""
        copies = self.batch_size // repeat
        for name in ("params", "base_mu", "leader_speed", "path_index", "ice_patches"):
            array = getattr(self, name)
            array[repeat:] = np.tile(array[:repeat], (copies - 1,) + (1,) * (array.ndim - 1))
        tile = (copies,) + (1,) * (states.ndim - 1)
        return np.tile(states, tile), np.tile(speeds, (copies, 1)), np.arange(self.batch_size)

    def _initial_states(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n_reset, R, n) initial states and (n_reset, R) speeds: the leader at its start pose,
        each follower at its pose or at its (l, ψ) from its direct leader's look-ahead point,
        all rolling straight."""
        s = self.scenario
        n = index.size
        poses = np.zeros((n, self.num_robots, 3))
        speeds = np.zeros((n, self.num_robots))
        poses[:, 0] = s.leader_start
        speeds[:, 0] = self.leader_speed[index]
        L = s.robot.look_ahead
        rand = s.randomization
        for j, start in enumerate(s.follower_start, start=1):
            heading = start.heading
            if start.l is not None:
                parent = poses[:, s.parents[j - 1]]
                parent_point = parent[:, :2] + L * np.stack(
                    [np.cos(parent[:, 2]), np.sin(parent[:, 2])], axis=-1
                )
                bearing = parent[:, 2] + start.psi
                point = parent_point + start.l * np.stack([np.cos(bearing), np.sin(bearing)], -1)
                xy = point - L * np.array([np.cos(heading), np.sin(heading)])
            else:
                xy = np.broadcast_to([start.x, start.y], (n, 2))
            poses[:, j, :2] = xy
            poses[:, j, 2] = heading
            speeds[:, j] = self.leader_speed[index] if start.speed is None else start.speed
        if rand is not None and (rand.position_noise > 0 or rand.heading_noise > 0):
            poses[:, 1:, :2] += self.rng.normal(0.0, rand.position_noise, (n, s.num_followers, 2))
            poses[:, 1:, 2] += self.rng.normal(0.0, rand.heading_noise, (n, s.num_followers))
        states = rolling_state(
            poses[..., 0], poses[..., 1], poses[..., 2], speeds, self.plant, s.robot
        )
        return states, speeds

    # --- stepping -------------------------------------------------------------------------
    def _update_mu(self, index: np.ndarray | None = None) -> None:
        if index is None:
            if not self._mu_varies:
                return
            index = np.arange(self.batch_size)
        points = self._full_state[index, :, :2]
        mu = self.scenario.friction.at(points, self.base_mu[index, None])
        if self.ice_patches.shape[1]:
            mu = on_ice(points, self.ice_patches[index], mu)
        self.mu[index] = mu

    def step(self, actions: np.ndarray) -> None:
        """Advance every formation by one control step.

        ``actions`` (B, R, 2), leader first: wheel torques (τ_right, τ_left) in N·m for robots
        whose action type is "torque", unicycle commands (v m/s, ω rad/s) for "unicycle".
        Finite values out of range are clipped (|τ| ≤ τ_max, |v| ≤ v_max, |ω| ≤ ω_max);
        NaN/inf raise ``ValueError`` before any state changes.
        """
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (self.batch_size, self.num_robots, 2):
            raise ValueError(
                f"BatchSim.step: actions shape {actions.shape} != "
                f"({self.batch_size}, {self.num_robots}, 2)"
            )
        if not np.isfinite(actions).all():
            b, r = np.argwhere(~np.isfinite(actions).all(axis=-1))[0]
            raise ValueError(
                f"BatchSim.step: non-finite action for formation {b}, robot {r}: {actions[b, r]}"
            )
        self.advance(actions)

    def advance(self, actions: np.ndarray) -> None:
        """:meth:`step` without its checks, for callers that made them (the env's compiled
        step): ``actions`` (B, R, 2) finite floats. μ under each robot is updated, the
        compiled kernel advances every formation, the clipped actions and the times are
        recorded."""
        if not (actions.dtype == np.float64 and actions.flags.c_contiguous
                and actions.flags.writeable):  # fmt: skip
            actions = np.array(actions, dtype=float, order="C")  # the kernel call's fixed type
        self._update_mu()
        self._step_function(self._plant_code, self._full_state, actions, *self._kernel_arguments)
        time = np.empty(self.batch_size)  # a new array: views and infos share the old one
        self._record(actions, self._action_bounds, self.last_action, self.steps, self._dt, time)
        time.setflags(write=False)
        self.time = time

    # --- derived quantities ---------------------------------------------------------------
    def kinematics(self) -> Kinematics:
        """Planar motion of every robot, arrays (B, R[, 2])."""
        command = self.last_action if self.plant == "kinematic" else None
        return kinematics(self.state, self.plant, self.scenario.robot, command)

    def look_ahead_points(self) -> np.ndarray:
        """(B, R, 2) look-ahead points P_j (L ahead of Pc, or of P0 for the kinematic plant)."""
        state = self.state
        L = self.scenario.robot.look_ahead
        return geometry.look_ahead_points(state[..., 0], state[..., 1], state[..., 2], L)

    def formation_errors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(l, ψ, γ) of every follower with respect to its direct leader, each (B, F)."""
        return geometry.formation_l_psi_gamma(
            self.look_ahead_points(), self.state[..., 2], self._parents
        )

    def desired_points(self) -> np.ndarray:
        """(B, R, 2) the desired formation from the leader pose and the (l_d, ψ_d) tree."""
        points = self.look_ahead_points()
        return geometry.desired_formation(
            points[:, 0],
            self.state[..., 2],
            self._parents,
            self._desired_distance,
            self._desired_bearing,
        )

    def shape_distortion(self) -> np.ndarray:
        """(B,) size-and-shape Procrustes distance d_P between actual and desired formation, m
        (compiled: :func:`formation_env.geometry_compiled.procrustes`)."""
        heading = np.ascontiguousarray(self.state[..., 2])
        return geometry_compiled.procrustes(
            self.look_ahead_points(), heading, self._parents, self._desired_distance,
            self._desired_bearing,
        )  # fmt: skip

    @property
    def look_ahead_offset(self) -> float:
        """Distance of the look-ahead point from P0 (L, or L + d on the dynamic plants)."""
        return look_ahead_offset(self.plant, self.scenario.robot)
