"""Scenarios: everything that defines an experiment, as data (DESIGN: data, not code paths).

A :class:`Scenario` names the plant, the robots, the formation tree with its desired (l_d, ψ_d),
the leader's path and speed, the ground friction (constant μ or a μ-map of patches), the initial
poses, the time steps and the episode length, and optionally the ranges that are randomised per
formation at every reset. Scenarios load from and save to YAML or JSON; the named presets of
the reference experiments live in :mod:`formation_env.presets`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from formation_env.params import (
    InnerLoopParams,
    RobotParams,
    SimParams,
    TractionParams,
    as_dict,
    from_dict,
)

PLANTS = ("kinematic", "rigid", "slip")


def _fail(owner: str, name: str, value: Any, allowed: str) -> None:
    raise ValueError(f"{owner}.{name} = {value!r} is outside the allowed range {allowed}")


@dataclass(frozen=True)
class FrictionPatch:
    """A region of the plane with its own μ: a disc (size = (radius,)) or an axis-aligned
    rectangle (size = (half_width, half_height)) centred at ``center``."""

    shape: str = "disc"
    center: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, ...] = (1.0,)
    mu: float = 0.3

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", tuple(float(c) for c in self.center))
        object.__setattr__(self, "size", tuple(float(s) for s in self.size))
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
        if not 0.0 < self.mu <= 1e6:
            _fail("Friction", "mu", self.mu, "(0, 1e6]")
        patches = tuple(
            p if isinstance(p, FrictionPatch) else FrictionPatch(**p) for p in self.patches
        )
        object.__setattr__(self, "patches", patches)

    def at(self, points: np.ndarray, base: np.ndarray | float | None = None) -> np.ndarray:
        """μ at points (..., 2); ``base`` (broadcastable to (...)) replaces the uniform μ."""
        points = np.asarray(points, dtype=float)
        mu = np.broadcast_to(self.mu if base is None else base, points.shape[:-1]).astype(float)
        for patch in self.patches:
            mu = np.where(patch.contains(points), patch.mu, mu)
        return mu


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
    uniformly per formation at every reset; each must start at the scenario's
    ``leader_start`` heading along it (``random_spline`` and ``l_shape`` start at the
    origin heading +x). None: the scenario's ``path``."""

    def __post_init__(self) -> None:
        if self.paths is not None:
            from formation_env import paths as path_module

            specs = tuple({"name": p} if isinstance(p, str) else dict(p) for p in self.paths)
            if not specs:
                _fail("Randomization", "paths", self.paths, "a non-empty list of path specs")
            for spec in specs:
                path_module.make(spec)  # validates names, keywords and values
            object.__setattr__(self, "paths", specs)
        for name, low_bound in (("mu_range", 0.0), ("leader_speed_range", -100.0)):
            value = getattr(self, name)
            if value is None:
                continue
            value = tuple(float(v) for v in value)
            object.__setattr__(self, name, value)
            if len(value) != 2 or not (low_bound < value[0] <= value[1] < 1e6):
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
        by_pose = self.x is not None and self.y is not None
        by_lpsi = self.l is not None and self.psi is not None
        if by_pose == by_lpsi:
            raise ValueError(
                f"FollowerStart needs exactly one of (x, y) or (l, psi); got {as_dict(self)}"
            )
        if by_lpsi and not 0.0 <= self.l < 1e4:
            _fail("FollowerStart", "l", self.l, "[0, 1e4)")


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

    def __post_init__(self) -> None:
        coerce = {
            "robot": RobotParams,
            "traction": TractionParams,
            "inner_loop": InnerLoopParams,
            "sim": SimParams,
            "friction": Friction,
            "randomization": Randomization,
        }
        for name, cls in coerce.items():
            value = getattr(self, name)
            if isinstance(value, dict):
                object.__setattr__(self, name, _from_mapping(cls, value))
        starts = tuple(
            s if isinstance(s, FollowerStart) else _from_mapping(FollowerStart, s)
            for s in self.follower_start
        )
        object.__setattr__(self, "follower_start", starts)
        for name in ("parents", "desired_distance", "desired_bearing", "leader_start"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "parents", tuple(int(p) for p in self.parents))
        path = {"name": self.path} if isinstance(self.path, str) else dict(self.path)
        object.__setattr__(self, "path", path)
        self._validate()

    def _validate(self) -> None:
        owner = f"Scenario({self.name!r})"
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
        if "name" not in self.path:
            _fail(owner, "path", self.path, "a mapping with a 'name'")
        if not -100.0 < self.leader_speed < 100.0:
            _fail(owner, "leader_speed", self.leader_speed, "(-100, 100) m/s")
        if len(self.leader_start) != 3:
            _fail(owner, "leader_start", self.leader_start, "(x, y, heading)")
        if not self.sim.control_dt <= self.episode_length <= 1e6:
            _fail(owner, "episode_length", self.episode_length, f"[{self.sim.control_dt}, 1e6] s")
        for name in ("formation_broken_distance", "collision_radius"):
            value = getattr(self, name)
            if value is not None and not 0.0 < value < 1e6:
                _fail(owner, name, value, "(0, 1e6) or None")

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
        return _from_mapping(cls, data)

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
        filename = FilePath(filename)
        text = filename.read_text()
        if filename.suffix in (".yaml", ".yml"):
            import yaml

            return cls.from_dict(yaml.safe_load(text))
        return cls.from_dict(json.loads(text))


def _to_plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _to_plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, tuple | list):
        return [_to_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    return value


def _from_mapping(cls: type, data: dict[str, Any] | None) -> Any:
    if data is None:
        return None
    return from_dict(cls, data)
