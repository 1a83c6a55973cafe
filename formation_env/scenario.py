"""Scenarios: everything that defines an experiment, as data (DESIGN: data, not code paths).

A :class:`Scenario` names the plant, the robots, the formation tree with its desired (l_d, ψ_d),
the leader's path and speed, the ground friction (constant μ or a μ-map of patches), the initial
poses, the time steps and the episode length, and optionally the ranges that are randomised per
formation at every reset. Scenarios load from and save to YAML or JSON; the named presets of
the reference experiments live in :mod:`formation_env.presets`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from formation_env.controller_model import ControllerModel
from formation_env.field_types import ScenarioError, coerce_fields, unknown_field
from formation_env.params import InnerLoopParams, RobotParams, SimParams, TractionParams
from formation_env.sensor_noise import NOISE_LEVELS, SensorNoise

PLANTS = ("kinematic", "rigid", "slip")
HEADING_LIMIT = 1e3
"""|heading| and |ψ| of a start, rad (any finite angle means the same as its wrap; this bound
only rejects absurd values)."""


def _fail(owner: str, name: str, value: Any, allowed: str) -> None:
    raise ScenarioError(owner, name, value, allowed, range_=True)


def _check_path(owner: str, name: str, spec: dict[str, Any]) -> None:
    """A path spec that :func:`formation_env.paths.make` accepts, else a ScenarioError."""
    from formation_env import paths

    try:
        paths.make(spec)
    except (ValueError, TypeError) as error:  # TypeError: a keyword paths.make does not take
        raise ScenarioError(owner, name, spec, f"a valid path spec ({error})") from None


@dataclass(frozen=True)
class FrictionPatch:
    """A region of the plane with its own μ: a disc (size = (radius,)) or an axis-aligned
    rectangle (size = (half_width, half_height)) centred at ``center``."""

    shape: str = "disc"
    center: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, ...] = (1.0,)
    mu: float = 0.3

    def __post_init__(self) -> None:
        coerce_fields(self, "FrictionPatch")
        if self.shape not in ("disc", "rectangle"):
            _fail("FrictionPatch", "shape", self.shape, "{'disc', 'rectangle'}")
        if len(self.size) != (1 if self.shape == "disc" else 2) or min(self.size) <= 0:
            _fail("FrictionPatch", "size", self.size, "(radius,) or (half_width, half_height), > 0")
        if not 0.0 < self.mu <= 1e3:
            _fail("FrictionPatch", "mu", self.mu, "(0, 1000]")

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean (...) for points (..., 2)."""
        offset = np.asarray(points) - np.asarray(self.center)
        if self.shape == "disc":
            return np.einsum("...i,...i->...", offset, offset) <= self.size[0] ** 2
        return (np.abs(offset[..., 0]) <= self.size[0]) & (np.abs(offset[..., 1]) <= self.size[1])


@dataclass(frozen=True)
class Friction:
    """Ground friction: μ everywhere, except inside ``patches`` (the last patch that contains a
    point wins). μ is sampled at each robot's reference point at the start of every control step
    and held over its physics substeps (an error bounded by speed × control_dt in patch edges)."""

    mu: float = 0.7
    patches: tuple[FrictionPatch, ...] = ()

    def __post_init__(self) -> None:
        coerce_fields(self, "Friction")
        if not 0.0 < self.mu <= 1e6:
            _fail("Friction", "mu", self.mu, "(0, 1e6]")

    def at(self, points: np.ndarray, base: np.ndarray | float | None = None) -> np.ndarray:
        """μ at points (..., 2); ``base`` (broadcastable to (...)) replaces the uniform μ."""
        points = np.asarray(points, dtype=float)
        mu = np.broadcast_to(self.mu if base is None else base, points.shape[:-1]).astype(float)
        for patch in self.patches:
            mu = np.where(patch.contains(points), patch.mu, mu)
        return mu


@dataclass(frozen=True)
class IcePatches:
    """Discs of low μ drawn per formation at every reset, on top of the scenario's μ-map: how
    many (an inclusive integer range), their radius and μ (uniform ranges) and the rectangle
    (x_min, x_max, y_min, y_max, m) their centres are drawn in."""

    count: tuple[int, int] = (0, 3)
    radius: tuple[float, float] = (1.0, 4.0)
    mu: tuple[float, float] = (0.05, 0.15)
    region: tuple[float, float, float, float] = (0.0, 40.0, -20.0, 20.0)

    def __post_init__(self) -> None:
        coerce_fields(self, "IcePatches")
        low, high = self.count
        if not 0 <= low <= high <= 32:
            _fail("IcePatches", "count", self.count, "(low, high) with 0 <= low <= high <= 32")
        for name, bounds in (("radius", (0.0, 1e3)), ("mu", (0.0, 1e3))):
            a, b = getattr(self, name)
            if not bounds[0] < a <= b <= bounds[1]:
                allowed = f"(low, high) with {bounds[0]:g} < low <= high <= {bounds[1]:g}"
                _fail("IcePatches", name, (a, b), allowed)
        x0, x1, y0, y1 = self.region
        if not (x0 <= x1 and y0 <= y1 and max(map(abs, self.region)) < 1e5):
            allowed = "(x_min <= x_max, y_min <= y_max), each |.| < 1e5 m"
            _fail("IcePatches", "region", self.region, allowed)


@dataclass(frozen=True)
class Randomization:
    """Ranges sampled independently per formation at every reset (domain randomisation).
    ``None`` leaves the nominal value."""

    mu_range: tuple[float, float] | None = None
    """Uniform range of the base μ (the patches keep their own μ)."""
    leader_speed_range: tuple[float, float] | None = None
    """Uniform range of the leader's desired (and initial) speed, m/s."""
    mass_scale: float | None = None
    """Each robot's mass and inertias are scaled by a factor uniform in [1 − s, 1 + s]."""
    position_noise: float = 0.0
    """Std of the Gaussian offset added to each follower's initial position, m."""
    heading_noise: float = 0.0
    """Std of the Gaussian offset added to each follower's initial heading, rad."""
    paths: tuple[dict[str, Any], ...] | None = None
    """The leader path family: path specs (:func:`formation_env.paths.make`), one drawn
    uniformly per formation at every reset; each should start at the scenario's
    ``leader_start`` heading along it (``random_spline`` and ``l_shape`` start at the
    origin heading +x); one that does not is accepted, and the leader first drives onto it.
    None: the scenario's ``path``."""
    ice_patches: IcePatches | None = None
    """Low-μ discs drawn per formation at every reset (None: the μ-map is the scenario's)."""

    def __post_init__(self) -> None:
        coerce_fields(self, "Randomization")
        if self.paths is not None:
            if not self.paths:
                _fail("Randomization", "paths", self.paths, "a non-empty list of path specs")
            for i, spec in enumerate(self.paths):
                _check_path("Randomization", f"paths[{i}]", spec)
        for name, low_bound in (("mu_range", 0.0), ("leader_speed_range", -100.0)):
            value = getattr(self, name)
            if value is None:
                continue
            if not (low_bound < value[0] <= value[1] < 1e6):
                _fail("Randomization", name, value, f"(low, high) with {low_bound} < low <= high")
        if self.mass_scale is not None and not 0.0 <= self.mass_scale < 1.0:
            _fail("Randomization", "mass_scale", self.mass_scale, "[0, 1)")
        for name in ("position_noise", "heading_noise"):
            if not 0.0 <= getattr(self, name) < 1e3:
                _fail("Randomization", name, getattr(self, name), "[0, 1000)")


@dataclass(frozen=True)
class FollowerStart:
    """A follower's initial condition: a pose (x, y, heading) of its reference point, or
    (l, ψ) from its direct leader's look-ahead point (paper A's "initial conditions") with its
    own heading. ``speed`` None means the leader's initial speed."""

    x: float | None = None
    y: float | None = None
    l: float | None = None  # noqa: E741 (the paper's name)
    psi: float | None = None
    heading: float = 0.0
    speed: float | None = None

    def __post_init__(self) -> None:
        coerce_fields(self, "FollowerStart")
        given = {k: getattr(self, k) for k in ("x", "y", "l", "psi")}
        given = {k: v for k, v in given.items() if v is not None}
        by_lpsi = set(given) == {"l", "psi"}
        if set(given) != {"x", "y"} and not by_lpsi:
            raise ScenarioError(
                "FollowerStart", "(x, y, l, psi)", given, "exactly one of (x, y) or (l, psi)"
            )
        if by_lpsi and not 0.0 <= self.l < 1e4:
            _fail("FollowerStart", "l", self.l, "[0, 1e4)")
        for name in ("heading", "psi"):
            value = getattr(self, name)
            if value is not None and not abs(value) <= HEADING_LIMIT:
                _fail("FollowerStart", name, value, f"[-{HEADING_LIMIT:g}, {HEADING_LIMIT:g}] rad")
        if self.speed is not None and not abs(self.speed) < 100.0:
            _fail("FollowerStart", "speed", self.speed, "(-100, 100) m/s")


@dataclass(frozen=True)
class Scenario:
    """One formation-control experiment. Robot 0 is the leader; robots 1..F are followers."""

    name: str = "custom"
    plant: str = "slip"
    """"kinematic", "rigid" (no slip) or "slip" (docs/physics.md)."""
    robot: RobotParams = field(default_factory=RobotParams)
    traction: TractionParams = field(default_factory=TractionParams)
    inner_loop: InnerLoopParams = field(default_factory=InnerLoopParams)
    sim: SimParams = field(default_factory=SimParams)
    parents: tuple[int, ...] = (0, 0)
    """Direct leader (robot index) of followers 1..F; each must be a lower index (a tree)."""
    desired_distance: tuple[float, ...] = (5.0, 5.0)
    """l_d per follower, m."""
    desired_bearing: tuple[float, ...] = (3 * math.pi / 4, -3 * math.pi / 4)
    """ψ_d per follower, rad (bearing of the follower seen from its leader, leader frame)."""
    path: dict[str, Any] = field(default_factory=lambda: {"name": "l_shape"})
    """The leader's reference path: a spec for :func:`formation_env.paths.make`."""
    leader_speed: float = 2.5
    """The leader's desired forward speed, m/s; also every robot's initial speed by default."""
    leader_start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """(x, y, heading) of the leader's reference point at t = 0."""
    follower_start: tuple[FollowerStart, ...] = (
        FollowerStart(x=-4.0, y=4.0),
        FollowerStart(x=-4.0, y=-4.0),
    )
    friction: Friction = field(default_factory=Friction)
    episode_length: float = 25.0
    """Seconds; the episode is truncated after round(episode_length / control_dt) steps."""
    leader_policy: str = "leader_io"
    """Name of the baseline that drives the leader (resolved by the faces, lazily)."""
    formation_broken_distance: float | None = 10.0
    """Procrustes distance (m) above which an episode terminates; None switches it off."""
    collision_radius: float | None = 0.3
    """Robot disc radius (m) for collision termination; None switches it off."""
    randomization: Randomization | None = None
    controller_model: ControllerModel = field(default_factory=ControllerModel)
    """What the model-based laws are told (model mismatch; formation_env.controller_model)."""
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
    """The robots' measurement errors, met by every policy (formation_env.sensor_noise); a
    name of ``NOISE_LEVELS`` ("none", "low", "high") is accepted."""
    actuation_delay: int = 0
    """Control steps (0–1000) between every follower's command and the plant: baselines and
    learners alike (the env option ``action_delay`` adds to it for the learners only)."""

    def __post_init__(self) -> None:
        if isinstance(self.sensor_noise, str):
            if self.sensor_noise not in NOISE_LEVELS:
                raise ScenarioError(self._owner, "sensor_noise", self.sensor_noise,
                                    f"a SensorNoise or one of {list(NOISE_LEVELS)}")  # fmt: skip
            object.__setattr__(self, "sensor_noise", NOISE_LEVELS[self.sensor_noise])
        coerce_fields(self, self._owner)
        self._validate()

    @property
    def _owner(self) -> str:
        return f"Scenario({self.name!r})"

    def _validate(self) -> None:
        owner = self._owner
        if self.plant not in PLANTS:
            _fail(owner, "plant", self.plant, str(list(PLANTS)))
        count = len(self.parents)
        if count < 1:
            _fail(owner, "parents", self.parents, "at least one follower")
        for j, parent in enumerate(self.parents, start=1):
            if not 0 <= parent < j:
                _fail(owner, "parents", self.parents, f"parents[{j - 1}] in [0, {j}) (a tree)")
        for name in ("desired_distance", "desired_bearing", "follower_start"):
            if len(getattr(self, name)) != count:
                _fail(owner, name, getattr(self, name), f"length {count} (one per follower)")
        if any(not 0.0 <= d < 1e4 for d in self.desired_distance):
            _fail(owner, "desired_distance", self.desired_distance, "[0, 1e4) m")
        if any(not -math.pi <= a <= math.pi for a in self.desired_bearing):
            _fail(owner, "desired_bearing", self.desired_bearing, "[-pi, pi] rad")
        _check_path(owner, "path", self.path)
        if not -100.0 < self.leader_speed < 100.0:
            _fail(owner, "leader_speed", self.leader_speed, "(-100, 100) m/s")
        self._validate_starts(owner)
        if not self.sim.control_dt <= self.episode_length <= 1e6:
            _fail(owner, "episode_length", self.episode_length, f"[{self.sim.control_dt}, 1e6] s")
        if not 0 <= self.actuation_delay <= 1000:
            _fail(owner, "actuation_delay", self.actuation_delay, "[0, 1000] control steps")
        for name in ("formation_broken_distance", "collision_radius"):
            value = getattr(self, name)
            if value is not None and not 0.0 < value < 1e6:
                _fail(owner, name, value, "(0, 1e6) or None")

    def _validate_starts(self, owner: str) -> None:
        """Starts inside the simulator's divergence box (a start outside it would end the
        first step as diverged) with bounded headings."""
        box = self.sim.divergence_position
        inside = f"(-{box:g}, {box:g}) m (sim.divergence_position)"
        x, y, heading = self.leader_start
        for name, value in (("leader_start[0]", x), ("leader_start[1]", y)):
            if not abs(value) < box:
                _fail(owner, name, value, inside)
        if not abs(heading) <= HEADING_LIMIT:
            _fail(owner, "leader_start[2]", heading, f"[-{HEADING_LIMIT:g}, {HEADING_LIMIT:g}] rad")
        for i, start in enumerate(self.follower_start):
            reach = abs(x) + abs(y) + (start.l or 0.0)
            for name in ("x", "y"):
                value = getattr(start, name)
                if value is not None and not abs(value) < box:
                    _fail(owner, f"follower_start[{i}].{name}", value, inside)
            if start.l is not None and not reach < box:
                _fail(owner, f"follower_start[{i}].l", start.l, inside + " from the leader")

    @functools.cached_property
    def model_robot(self) -> RobotParams:
        """The robot parameters the model-based laws invert (``controller_model``)."""
        return self.controller_model.robot(self.robot)

    @functools.cached_property
    def model_traction(self) -> TractionParams:
        """The traction shape the model-based laws assume (``controller_model``)."""
        return self.controller_model.traction_of(self.traction)

    @property
    def num_followers(self) -> int:
        return len(self.parents)

    @property
    def num_robots(self) -> int:
        return len(self.parents) + 1

    @property
    def max_steps(self) -> int:
        """Control steps per episode."""
        return int(round(self.episode_length / self.sim.control_dt))

    def replace(self, **changes: Any) -> Scenario:
        """A copy with fields changed; unknown names raise ``ValueError`` listing valid ones."""
        valid = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - valid)
        if unknown:
            raise ValueError(f"Scenario: unknown field(s) {unknown}; valid fields: {sorted(valid)}")
        return dataclasses.replace(self, **changes)

    @property
    def path_specs(self) -> tuple[dict[str, Any], ...]:
        """The leader's path family: ``randomization.paths`` or just ``(path,)``."""
        rand = self.randomization
        return rand.paths if rand is not None and rand.paths is not None else (self.path,)

    def make_path(self, index: int = 0):
        """The leader's path object (see :mod:`formation_env.paths`): entry ``index`` of the
        path family (``BatchSim.path_index`` says which one each formation follows)."""
        from formation_env import paths

        return paths.make(self.path_specs[index])

    def make_path_pool(self):
        """All paths of the family as a :class:`formation_env.paths.PathPool`."""
        from formation_env import paths

        return paths.PathPool(self.path_specs)

    # --- serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return _to_plain(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """A scenario from a mapping of its fields (nested mappings for the nested dataclasses);
        a wrong type, value or unknown key raises :class:`ScenarioError` naming the field."""
        if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
            names = ", ".join(f.name for f in fields(cls))
            raise ScenarioError("scenario", "", data, f"a mapping of Scenario fields ({names})")
        unknown_field(cls, data, f"Scenario({data.get('name', 'custom')!r})", "")
        return cls(**data)

    def save(self, filename: str | FilePath) -> None:
        """Write YAML (.yaml/.yml) or JSON (anything else)."""
        filename = FilePath(filename)
        data = self.to_dict()
        if filename.suffix in (".yaml", ".yml"):
            import yaml

            filename.write_text(yaml.safe_dump(data, sort_keys=False))
        else:
            filename.write_text(json.dumps(data, indent=2))

    @classmethod
    def load(cls, filename: str | FilePath) -> Scenario:
        """A scenario from YAML (.yaml/.yml) or JSON; a malformed file or a bad field raises
        :class:`ScenarioError` naming the file, the field, the value and what is expected."""
        filename = FilePath(filename)
        text = filename.read_text()
        try:
            return cls.from_dict(_parse(text, yaml_file=filename.suffix in (".yaml", ".yml")))
        except ScenarioError as error:
            raise error.in_file(str(filename)) from None


def _parse(text: str, yaml_file: bool) -> Any:
    import yaml

    try:
        return yaml.safe_load(text) if yaml_file else json.loads(text)
    except (yaml.YAMLError, json.JSONDecodeError) as error:
        kind = "YAML" if yaml_file else "JSON"
        raise ScenarioError("scenario", "", text[:60], f"valid {kind} ({error})") from None


def _to_plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _to_plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, tuple | list):
        return [_to_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    return value
