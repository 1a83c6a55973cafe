"""Paper A's experiments A1–A3 (docs/reproduction.md): ITVSMC and SMC behind a Kanayama leader.

Every experiment runs through :func:`baselines.rollout.rollout` on the kinematic presets
``paper_a_case1`` (A1, A3) and ``paper_a_case2`` (A2). The verdict quantities are evaluated on
EVERY control step inside the run (a rollout hook); the stored time series are subsampled
(``record_every``). Results are plain python (floats, lists, dicts), ready for JSON.

- :func:`run_a1`, :func:`run_a2`: one run dict each (keys below).
- :func:`run_a3`: ``{"itvsmc", "smc", "itvsmc_disturbed", "smc_disturbed"}`` run dicts (ITVSMC
  designed for the disturbance bound 0.1 in all four, the disturbance 0.1·sin(2t) on v_F and ω_F
  added after the policy's clip in the ``*_disturbed`` ones) plus ``"table"``, the comparison
  rows the criteria ask to report.
- :func:`run_paper_a`: all three in ONE rollout (the fast path, ~30 s): paper A's leader is
  the same in both cases and its followers only see the leader, so the six followers of cases
  1 and 2 fly in one formation, and the five controller variants are five formations of the
  batch. Returns ``{"A1": run, "A2": run, "A3": {...}, "meta": {...}}``.
- :func:`plot_paper_a`: PNG figures of a :func:`run_paper_a` result.

A run dict holds ``controller``, ``scenario``, ``disturbed``, ``followers`` (robot indices),
``t`` (s), per-follower series (lists of F lists) ``e1`` (m), ``e2`` (rad), ``s1``, ``s2``,
``v_cmd``, ``omega_cmd`` (before the clip), ``v``, ``omega`` (after it), ``x``, ``y`` (per robot,
leader first, m), ``path`` (reference samples), ``parameters`` (A1 … Phi2 per follower),
``verdict`` (the quantities of the reproduction criteria) and ``metrics`` (the comparison values).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines.base import Policy
from baselines.kanayama import Kanayama
from baselines.rollout import rollout
from baselines.sliding_mode import ITVSMC, SMC
from formation_env import presets
from formation_env.observe import FormationView
from formation_env.scenario import Scenario

DISTURBANCE_AMPLITUDE = 0.1
"""A3's additive disturbance amplitude on v_F (m/s) and ω_F (rad/s)."""
DISTURBANCE_FREQUENCY = 2.0
"""A3's disturbance angular frequency (rad/s): d(t) = 0.1 sin(2 t)."""
TAIL = (85.0, 90.0)
"""The window of the steady-state verdict (s)."""
SETTLED = 1e-3
"""The 'time to |e| < 1e-3' threshold."""
A3_VARIANTS = ("itvsmc", "smc", "itvsmc_disturbed", "smc_disturbed")
_SERIES = {
    "e1": ("error", 0),
    "e2": ("error", 1),
    "s1": ("surface", 0),
    "s2": ("surface", 1),
    "v_cmd": ("command", 0),
    "omega_cmd": ("command", 1),
    "v": ("clipped", 0),
    "omega": ("clipped", 1),
}


class _Split(Policy):
    """Followers: formation b takes the command of the part whose ``formations`` contain b.

    Every part acts on the whole batch (its formations are independent, so the extra work only
    costs time and saves slicing the view); ``last_internals`` and ``parameters()`` are
    assembled per formation from the owning part.
    """

    name = "split"
    role = "followers"
    action_type = "unicycle"

    def __init__(self, parts: Sequence[tuple[Policy, Sequence[int]]]) -> None:
        self.parts = [(policy, _selector(formations)) for policy, formations in parts]
        self.members = [set(np.asarray(formations, dtype=int).tolist()) for _, formations in parts]

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        for policy, _ in self.parts:
            policy.reset(view, mask)

    def act(self, view: FormationView) -> np.ndarray:
        out = np.empty((*view.distance.shape, 2))
        internals: dict[str, np.ndarray] = {}
        for policy, formations in self.parts:
            out[formations] = policy.act(view)[formations]
            for key, value in policy.last_internals.items():
                if key not in internals:
                    internals[key] = np.empty_like(value)
                internals[key][formations] = value[formations]
        self.last_internals = internals
        return out

    def parameters(self) -> dict[str, np.ndarray]:
        merged: dict[str, np.ndarray] = {}
        for policy, formations in self.parts:
            for key, value in policy.parameters().items():
                merged.setdefault(key, np.full_like(value, np.nan))[formations] = value[formations]
        return merged


def _selector(formations: Sequence[int]) -> slice | np.ndarray:
    """A slice for a contiguous run of formations (a view, not a copy, every step), else the
    index array."""
    index = np.asarray(formations, dtype=int)
    if index.size and index[0] >= 0 and np.array_equal(index, index[0] + np.arange(index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


class _Recorder:
    """Rollout hook: the verdict quantities on every step, the series every ``every``-th."""

    def __init__(
        self, policy: Policy, steps: int, every: int, bounds: np.ndarray, dt: float
    ) -> None:
        self.policy, self.every, self.bounds, self.dt = policy, every, bounds, dt
        self.count = 0
        self.last_time = 0.0
        self.rows = steps // every + 1
        self.series: dict[str, np.ndarray] = {}

    def __call__(self, view: FormationView, sim: Any) -> None:
        it = self.policy.last_internals
        error, surface, command = it["error"], it["surface"], it["command"]
        t = float(it["time"][0])
        self.last_time = t
        abs_error, abs_surface, abs_command = np.abs(error), np.abs(surface), np.abs(command)
        if self.count == 0:
            params = self.policy.parameters()
            self.phi = np.stack((params["Phi1"], params["Phi2"]), axis=-1)
            self.s0 = abs_surface.copy()
            self.ratio = np.zeros_like(error)
            self.peak = np.zeros_like(error)
            self.peak_clipped = np.zeros_like(error)
            self.square = np.zeros_like(error)
            self.tail = np.zeros_like(error)
            self.tail_count = 0
            self.above = np.full_like(error, -1.0)  # last time |e| ≥ SETTLED
            self.reached = np.full_like(error, np.nan)  # first time |s| ≤ Φ
            self.clipped_steps = np.zeros(error.shape[:-1], dtype=np.int64)
            for key in ("time", *_SERIES, "applied"):
                shape = (self.rows,) if key == "time" else (self.rows, *error.shape[:-1])
                self.series[key] = np.empty(shape if key != "applied" else (*shape, 2))
        ratio = abs_surface / self.phi
        np.maximum(self.ratio, ratio, out=self.ratio)
        np.maximum(self.peak, abs_command, out=self.peak)
        np.maximum(self.peak_clipped, np.abs(it["clipped"]), out=self.peak_clipped)
        self.square += error * error
        if TAIL[0] - 1e-9 <= t < TAIL[1]:
            self.tail += abs_error
            self.tail_count += 1
        np.putmask(self.above, abs_error >= SETTLED, t)
        np.putmask(self.reached, np.isnan(self.reached) & (ratio <= 1.0), t)
        self.clipped_steps += np.any(abs_command > self.bounds, axis=-1)
        if self.count % self.every == 0:
            row = self.count // self.every
            self.series["time"][row] = t
            for key, (name, channel) in _SERIES.items():
                self.series[key][row] = it[name][..., channel]
            self.series["applied"][row] = sim.last_action[:, 1:]
        self.count += 1

    def extract(self, formation: int, followers: slice) -> dict[str, Any]:
        """Plain-python results of formation ``formation``'s followers ``followers``."""
        pick = (formation, followers)
        rows = (self.count - 1) // self.every + 1
        out: dict[str, Any] = {"t": self.series["time"][:rows].tolist()}
        for key in _SERIES:
            out[key] = self.series[key][:rows, formation, followers].T.tolist()
        applied = self.series["applied"][:rows, formation, followers]
        out["v_applied"], out["omega_applied"] = (
            applied[..., 0].T.tolist(),
            applied[..., 1].T.tolist(),
        )
        dt_count = max(self.count, 1)
        ratio, bounds = self.ratio[pick], self.bounds
        tail = (
            self.tail[pick] / self.tail_count if self.tail_count else np.full(ratio.shape, np.nan)
        )
        # |e| < SETTLED from one step after the last step at or above it; never above: 0;
        # still above on the last step: not settled (None).
        above = self.above[pick]
        settled = np.where(above < 0.0, 0.0, above + self.dt)
        settled = np.where(above >= self.last_time, np.nan, settled)
        out["verdict"] = {
            "steps": self.count,
            "max_abs_s0": float(self.s0[pick].max()),
            "abs_s0": self.s0[pick].tolist(),
            "max_s_over_phi": float(ratio.max()),
            "s_over_phi": ratio.tolist(),
            "max_v_cmd_over_bound": float(self.peak[pick][..., 0].max() / bounds[0]),
            "max_omega_cmd_over_bound": float(self.peak[pick][..., 1].max() / bounds[1]),
            "mean_abs_e_85_90": _nan_to_none(tail),
            "max_mean_abs_e_85_90": float(tail.max()) if self.tail_count else None,
            "tail_steps": self.tail_count,
        }
        reached = self.reached[pick]
        out["metrics"] = {
            "steady_state_abs_e": _nan_to_none(tail),
            "rms_e": np.sqrt(self.square[pick] / dt_count).tolist(),
            "time_to_1e-3": _nan_to_none(settled),
            "peak_v_cmd": self.peak[pick][..., 0].tolist(),
            "peak_omega_cmd": self.peak[pick][..., 1].tolist(),
            "peak_v": self.peak_clipped[pick][..., 0].tolist(),
            "peak_omega": self.peak_clipped[pick][..., 1].tolist(),
            "clipped_steps": self.clipped_steps[pick].tolist(),
            "reaching_time": _nan_to_none(reached),
            "reaching_phase": _nan_to_none(np.max(reached, axis=-1)),
        }
        return out


def _nan_to_none(array: np.ndarray) -> Any:
    return np.where(np.isnan(array), None, array).tolist()


def _disturbance(batch: int, robots: int, disturbed: Sequence[int]) -> Callable:
    shape = np.zeros((batch, robots, 2))
    shape[list(disturbed), 1:] = DISTURBANCE_AMPLITUDE

    def disturbance(t: float) -> np.ndarray:
        return shape * math.sin(DISTURBANCE_FREQUENCY * t)

    return disturbance


def _design_for(disturbed: bool) -> dict[str, Any]:
    return {"disturbance_bound": DISTURBANCE_AMPLITUDE if disturbed else 0.0}


def _execute(
    scenario: Scenario,
    parts: Sequence[tuple[Policy, Sequence[int]]],
    disturbed: Sequence[int],
    progress: Callable[[int], None] | None,
    record_every: int,
    steps: int | None,
) -> tuple[_Recorder, Any, _Split]:
    if not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every = {record_every!r} must be an integer >= 1")
    batch = sum(len(f) for _, f in parts)
    followers = _Split(parts)
    steps = scenario.max_steps if steps is None else steps
    bounds = np.array([scenario.robot.speed_max, scenario.robot.turn_rate_max])
    recorder = _Recorder(followers, steps, record_every, bounds, scenario.sim.control_dt)
    trajectory = rollout(
        scenario,
        Kanayama(scenario=scenario),
        followers,
        batch_size=batch,
        steps=steps,
        record_every=record_every,
        disturbance=_disturbance(batch, scenario.num_robots, disturbed) if disturbed else None,
        hook=recorder,
        progress=progress,
    )
    return recorder, trajectory, followers


def _run_dict(
    recorder: _Recorder,
    trajectory: Any,
    followers: _Split,
    formation: int,
    robots: slice,
    *,
    controller: str,
    scenario: str,
    disturbed: bool,
    path_samples: np.ndarray,
) -> dict[str, Any]:
    followers_slice = slice(robots.start - 1, robots.stop - 1)
    out = {
        "controller": controller,
        "scenario": scenario,
        "disturbed": disturbed,
        "disturbance": f"{DISTURBANCE_AMPLITUDE} sin({DISTURBANCE_FREQUENCY} t)"
        if disturbed
        else None,
        "followers": list(range(robots.start, robots.stop)),
    }
    out.update(recorder.extract(formation, followers_slice))
    chosen = [0, *range(robots.start, robots.stop)]
    position = trajectory.position[:, formation, chosen]
    out["x"], out["y"] = position[..., 0].T.tolist(), position[..., 1].T.tolist()
    out["trajectory_t"] = trajectory.time.tolist()
    out["path"] = {"x": path_samples[:, 0].tolist(), "y": path_samples[:, 1].tolist()}
    params = followers.parameters()
    out["parameters"] = {k: v[formation, followers_slice].tolist() for k, v in params.items()}
    for (policy, _), members in zip(followers.parts, followers.members, strict=True):
        if formation in members and getattr(policy, "design_details", None):
            out["design"] = {
                k: v[formation, followers_slice].tolist() for k, v in policy.design_details.items()
            }
    return out


def _path_samples(scenario: Scenario) -> np.ndarray:
    reference = scenario.make_path().reference(np.linspace(0.0, scenario.episode_length, 901))
    return np.stack((reference.x, reference.y), axis=-1)


def run_a1(progress=None, record_every: int = 10, steps: int | None = None) -> dict[str, Any]:
    """A1: ITVSMC, three followers from distinct starts into one slot (paper A case 1)."""
    return _single("paper_a_case1", progress, record_every, steps)


def run_a2(progress=None, record_every: int = 10, steps: int | None = None) -> dict[str, Any]:
    """A2: ITVSMC, three followers from one start into three slots (paper A case 2)."""
    return _single("paper_a_case2", progress, record_every, steps)


def _single(name: str, progress, record_every: int, steps: int | None) -> dict[str, Any]:
    scenario = presets.get(name)
    recorder, trajectory, followers = _execute(
        scenario, [(ITVSMC(**_design_for(False)), [0])], (), progress, record_every, steps
    )
    return _run_dict(
        recorder, trajectory, followers, 0, slice(1, scenario.num_robots),
        controller="itvsmc", scenario=name, disturbed=False, path_samples=_path_samples(scenario),
    )  # fmt: skip


def run_a3(progress=None, record_every: int = 10, steps: int | None = None) -> dict[str, Any]:
    """A3: SMC vs ITVSMC on case 1, with and without the disturbance (one rollout, B = 4)."""
    scenario = presets.get("paper_a_case1")
    parts = [(ITVSMC(**_design_for(True)), [0, 1]), (SMC(), [2, 3])]
    recorder, trajectory, followers = _execute(
        scenario, parts, (1, 3), progress, record_every, steps
    )
    samples = _path_samples(scenario)
    out = {
        variant: _run_dict(
            recorder,
            trajectory,
            followers,
            b,
            slice(1, scenario.num_robots),
            controller=variant.split("_")[0],
            scenario=scenario.name,
            disturbed=variant.endswith("disturbed"),
            path_samples=samples,
        )  # fmt: skip
        for b, variant in enumerate(("itvsmc", "itvsmc_disturbed", "smc", "smc_disturbed"))
    }
    out = {variant: out[variant] for variant in A3_VARIANTS}
    out["table"] = comparison_table(out)
    return out


def merged_scenario() -> Scenario:
    """Cases 1 and 2 as one formation: the same leader, followers 1–3 of case 1, 4–6 of case 2."""
    case1, case2 = presets.get("paper_a_case1"), presets.get("paper_a_case2")
    follower_fields = {"name", "follower_start", "parents", "desired_distance", "desired_bearing"}
    same = {k: v for k, v in case1.to_dict().items() if k not in follower_fields}
    other = {k: v for k, v in case2.to_dict().items() if k not in follower_fields}
    if same != other:
        raise ValueError("paper_a_case1 and paper_a_case2 differ beyond their followers")
    return case1.replace(
        name="paper_a_cases_1_2",
        follower_start=case1.follower_start + case2.follower_start,
        parents=case1.parents + case2.parents,
        desired_distance=case1.desired_distance + case2.desired_distance,
        desired_bearing=case1.desired_bearing + case2.desired_bearing,
    )


def run_paper_a(progress=None, record_every: int = 10, steps: int | None = None) -> dict[str, Any]:
    """A1, A2 and A3 in one rollout (see the module docstring); ``progress(n)`` per step."""
    started = time.perf_counter()
    scenario = merged_scenario()
    case1 = presets.get("paper_a_case1")
    f1 = case1.num_followers
    # formation: 0 A1/A2 ITVSMC (D = 0); 1, 2 A3 ITVSMC (D = 0.1); 3, 4 A3 SMC; 2, 4 disturbed.
    parts = [
        (ITVSMC(**_design_for(False)), [0]),
        (ITVSMC(**_design_for(True)), [1, 2]),
        (SMC(), [3, 4]),
    ]
    recorder, trajectory, followers = _execute(
        scenario, parts, (2, 4), progress, record_every, steps
    )
    samples = _path_samples(scenario)
    first, second = slice(1, 1 + f1), slice(1 + f1, scenario.num_robots)

    def run(b: int, robots: slice, controller: str, name: str, disturbed: bool) -> dict:
        return _run_dict(
            recorder, trajectory, followers, b, robots, controller=controller, scenario=name,
            disturbed=disturbed, path_samples=samples,
        )  # fmt: skip

    a3 = {
        "itvsmc": run(1, first, "itvsmc", "paper_a_case1", False),
        "smc": run(3, first, "smc", "paper_a_case1", False),
        "itvsmc_disturbed": run(2, first, "itvsmc", "paper_a_case1", True),
        "smc_disturbed": run(4, first, "smc", "paper_a_case1", True),
    }
    a3["table"] = comparison_table(a3)
    return {
        "A1": run(0, first, "itvsmc", "paper_a_case1", False),
        "A2": run(0, second, "itvsmc", "paper_a_case2", False),
        "A3": a3,
        "meta": {
            "steps": recorder.count,
            "control_dt": scenario.sim.control_dt,
            "record_every": record_every,
            "runtime_s": time.perf_counter() - started,
            "layout": "one rollout: formation 0 = A1 (robots 1-3) + A2 (robots 4-6); "
            "1, 2 = A3 ITVSMC (2 disturbed); 3, 4 = A3 SMC (4 disturbed)",
        },
    }


def comparison_table(a3: dict[str, Any]) -> list[dict[str, Any]]:
    """A3's rows: one per (variant, follower) with the values docs/reproduction.md reports."""
    rows = []
    for variant in A3_VARIANTS:
        run = a3[variant]
        m, v = run["metrics"], run["verdict"]
        for j, robot in enumerate(run["followers"]):
            rows.append(
                {
                    "variant": variant,
                    "follower": robot,
                    "e1_ss": m["steady_state_abs_e"][j][0],
                    "e2_ss": m["steady_state_abs_e"][j][1],
                    "rms_e1": m["rms_e"][j][0],
                    "rms_e2": m["rms_e"][j][1],
                    "t_1e-3_e1": m["time_to_1e-3"][j][0],
                    "t_1e-3_e2": m["time_to_1e-3"][j][1],
                    "peak_v_cmd": m["peak_v_cmd"][j],
                    "peak_omega_cmd": m["peak_omega_cmd"][j],
                    "clipped_steps": m["clipped_steps"][j],
                    "reaching_phase": m["reaching_phase"][j],
                    "max_s_over_phi": max(v["s_over_phi"][j]),
                    "abs_s0": max(v["abs_s0"][j]),
                }
            )
    return rows


TABLE_HEADERS = {
    "variant": "variant",
    "follower": "follower",
    "e1_ss": r"e1_ss: mean \|e1\|, 85–90 s (m)",
    "e2_ss": r"e2_ss: mean \|e2\|, 85–90 s (rad)",
    "rms_e1": "RMS e1 (m)",
    "rms_e2": "RMS e2 (rad)",
    "t_1e-3_e1": r"time to \|e1\| < 1e-3 (s)",
    "t_1e-3_e2": r"time to \|e2\| < 1e-3 (s)",
    "peak_v_cmd": r"peak \|v_cmd\| (m/s)",
    "peak_omega_cmd": r"peak \|ω_cmd\| (rad/s)",
    "clipped_steps": "clipped steps",
    "reaching_phase": "reaching phase (s)",
    "max_s_over_phi": r"max \|s_i\|/Φ_i",
    "abs_s0": r"max \|s(0)\| (m or rad)",
}
"""Markdown header of each :func:`comparison_table` key (``|`` escaped for table cells)."""


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """A markdown table of :func:`comparison_table` rows (for docs/sliding_mode.md), headed by
    :data:`TABLE_HEADERS` (the rows keep their keys)."""
    keys = list(rows[0])
    headers = [TABLE_HEADERS.get(key, key) for key in keys]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(keys)]
    for row in rows:
        cells = []
        for key in keys:
            value = row[key]
            if isinstance(value, float):
                cells.append(f"{value:.3g}")
            else:
                cells.append("—" if value is None else str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --- figures ---------------------------------------------------------------------------------
def plot_paper_a(results: dict[str, Any], out_dir: str | FilePath) -> list[str]:
    """PNG figures (matplotlib, no pyplot state) of a :func:`run_paper_a` result.

    Writes ``A1_*`` and ``A2_*`` (trajectories, errors, sliding, inputs) and ``A3_*``
    (trajectories, errors, sliding, inputs of the four variants) into ``out_dir`` (created if
    missing); returns the paths written. Experiments missing from ``results`` are skipped.
    The figures are drawn by :mod:`baselines.reproduction.figures_a`.
    """
    from baselines.reproduction import figures_a

    return figures_a.plot_paper_a(results, out_dir)


__all__ = [
    "comparison_table",
    "markdown_table",
    "merged_scenario",
    "plot_paper_a",
    "run_a1",
    "run_a2",
    "run_a3",
    "run_paper_a",
]


# --- the `formation reproduce` interface -----------------------------------------------------
JOBS = {"A": 90_000}
"""Runner jobs → control steps: one rollout runs A1, A2 and A3 (:func:`run_paper_a`)."""


def run_job(key: str, progress=None) -> dict[str, Any]:
    """The runner's job ``key`` (only "A")."""
    if key not in JOBS:
        raise ValueError(f"unknown paper-A job {key!r}; valid: {sorted(JOBS)}")
    return run_paper_a(progress=progress, record_every=50)


def _itvsmc_check(run: dict[str, Any]) -> dict[str, Any]:
    v = run["verdict"]
    return {
        "condition": "|s(0)| <= 1e-12; |s| <= Phi every step; pre-clip command within the "
        "bounds; mean |e| over 85-90 s <= 1e-5",
        "max_abs_s0": v["max_abs_s0"],
        "max_s_over_phi": v["max_s_over_phi"],
        "max_v_cmd_over_bound": v["max_v_cmd_over_bound"],
        "max_omega_cmd_over_bound": v["max_omega_cmd_over_bound"],
        "max_mean_abs_e_85_90": v["max_mean_abs_e_85_90"],
        "passed": v["max_abs_s0"] <= 1e-12
        and v["max_s_over_phi"] <= 1.0
        and v["max_v_cmd_over_bound"] <= 1.0
        and v["max_omega_cmd_over_bound"] <= 1.0
        and v["max_mean_abs_e_85_90"] is not None
        and v["max_mean_abs_e_85_90"] <= 1e-5,
    }


def checks(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The reproduction criteria for A1–A3 (what holds by construction; A3 is reported)."""
    a3 = results["A3"]
    itvsmc_ok = all(
        a3[v]["verdict"]["max_abs_s0"] <= 1e-12 and a3[v]["verdict"]["max_s_over_phi"] <= 1.0
        for v in ("itvsmc", "itvsmc_disturbed")
    )
    smc_phases = [a3[v]["metrics"]["reaching_phase"] for v in ("smc", "smc_disturbed")]
    smc_ok = all(
        max((p for p in phase if p is not None), default=0.0) > 1.0 for phase in smc_phases
    )
    return {
        "A1": _itvsmc_check(results["A1"]),
        "A2": _itvsmc_check(results["A2"]),
        "A3": {
            "condition": "ITVSMC: s(0) = 0 and |s| <= Phi with and without the disturbance; "
            "SMC: s(0) = e(0) and a reaching phase longer than 1 s",
            "smc_reaching_phase_s": smc_phases,
            "passed": itvsmc_ok and smc_ok,
        },
    }


def assemble(raw: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The runner's results for paper A: A1, A2, A3 and their checks."""
    out = {key: raw["A"][key] for key in ("A1", "A2", "A3")}
    out["paper_a_meta"] = raw["A"]["meta"]
    out["checks_a"] = checks(out)
    return out


def markdown(results: dict[str, Any]) -> list[str]:
    """Paper A's section of results.md."""
    lines = [
        "## Paper A (A1–A3)",
        "",
        "| id | max abs s(0) | max abs s / Phi | max pre-clip v/3, omega/4 | "
        "max mean abs e, 85–90 s | criterion |",
        "|---|---|---|---|---|---|",
    ]
    for key in ("A1", "A2"):
        c = results["checks_a"][key]
        lines.append(
            f"| {key} | {c['max_abs_s0']:.1e} | {c['max_s_over_phi']:.3f} | "
            f"{c['max_v_cmd_over_bound']:.2f}, {c['max_omega_cmd_over_bound']:.2f} | "
            f"{c['max_mean_abs_e_85_90']:.1e} | {'pass' if c['passed'] else 'FAIL'} |"
        )
    a3 = results["checks_a"]["A3"]
    lines += [
        "",
        f"A3 ({'pass' if a3['passed'] else 'FAIL'}): {a3['condition']}. "
        "Comparison (reported, not asserted):",
        "",
        markdown_table(results["A3"]["table"]),
        "",
    ]
    return lines
