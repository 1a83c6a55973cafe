"""Paper B's examples B1–B4 (docs/reproduction.md): the V formation on the L-shape, ± slip.

B1 no slip, B2 μ = 0.7 and B3 μ = 0.3 with the slip-unaware laws (``leader_io``, ``lpsi_io``);
B4 μ = 0.3 with the slip-sensitive laws (``leader_slip``, ``lpsi_slip``). Each run is one
formation at 1 kHz for 25 s through :func:`baselines.rollout.rollout`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

import baselines
from baselines.rollout import rollout
from formation_env.presets import get as get_scenario

EXPERIMENTS: dict[str, tuple[str, str, str, str]] = {
    "B1": ("paper_b_no_slip", "leader_io", "lpsi_io", "no slip, slip-unaware laws"),
    "B2": ("paper_b_mu07", "leader_io", "lpsi_io", "mu = 0.7, slip-unaware laws"),
    "B3": ("paper_b_mu03", "leader_io", "lpsi_io", "mu = 0.3, slip-unaware laws"),
    "B4": ("paper_b_mu03", "leader_slip", "lpsi_slip", "mu = 0.3, slip-sensitive laws"),
}
CORNER_WINDOW = (4.0, 10.0)
"""Seconds: the leader reaches the L corner at x = 10 m after 4 s at 2.5 m/s."""


def _at(t: np.ndarray, values: np.ndarray, when: float) -> float:
    return float(values[int(np.argmin(np.abs(t - when)))])


def metrics(t: np.ndarray, procrustes: np.ndarray) -> dict[str, float]:
    """The numbers the reproduction criteria speak of, from a d_P(t) series."""
    corner = (t >= CORNER_WINDOW[0]) & (t <= CORNER_WINDOW[1])
    late = t >= 15.0
    last5 = t >= t[-1] - 5.0
    seconds = np.arange(10.0, 20.0 + 1e-9, 1.0)
    return {
        "peak": float(procrustes.max()),
        "peak_time": float(t[np.argmax(procrustes)]),
        "corner_peak": float(procrustes[corner].max()),
        "corner_peak_time": float(t[corner][np.argmax(procrustes[corner])]),
        "at_4s": _at(t, procrustes, 4.0),
        "at_15s": _at(t, procrustes, 15.0),
        "at_20s": _at(t, procrustes, 20.0),
        "at_25s": _at(t, procrustes, 25.0),
        "max_after_15s": float(procrustes[late].max()),
        "growth_last_5s": float(procrustes[last5][-1] - procrustes[last5][0]),
        "decreasing_10_to_20s": bool(np.all(np.diff([_at(t, procrustes, s) for s in seconds]) < 0)),
    }


def run_experiment(
    key: str, record_every: int = 10, progress: Callable[[int], None] | None = None
) -> dict[str, Any]:
    """Run one of B1–B4; plain-python results (lists), ready for JSON."""
    scenario_name, leader_name, follower_name, title = EXPERIMENTS[key]
    scenario = get_scenario(scenario_name)
    trajectory = rollout(
        scenario,
        baselines.make(leader_name, scenario=scenario),
        baselines.make(follower_name),
        record_every=record_every,
        progress=progress,
    )
    t = trajectory.time
    procrustes = trajectory.procrustes[:, 0]
    return {
        "title": title,
        "scenario": scenario_name,
        "leader": leader_name,
        "followers": follower_name,
        "t": t.tolist(),
        "procrustes": procrustes.tolist(),
        "diverged": bool(trajectory.diverged[0]),
        "positions": trajectory.look_ahead[:, 0].tolist(),
        "desired": trajectory.desired[:, 0].tolist(),
        "metrics": metrics(t, procrustes),
    }


def checks(results: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The reproduction criteria for B1–B4 (each: the condition, the numbers, whether it holds)."""
    m = {k: v["metrics"] for k, v in results.items()}
    out: dict[str, dict[str, Any]] = {}
    if "B1" in m:
        out["B1"] = {
            "condition": "d_P rises at the corner; d_P < 0.05 m from t = 15 s on",
            "corner_peak": m["B1"]["corner_peak"],
            "max_after_15s": m["B1"]["max_after_15s"],
            "passed": m["B1"]["corner_peak"] > m["B1"]["at_4s"] and m["B1"]["max_after_15s"] < 0.05,
        }
    if "B2" in m and "B1" in m:
        out["B2"] = {
            "condition": "bounded; larger corner peak than B1; d_P(20) >= 1.5 x B1's",
            "corner_peak": m["B2"]["corner_peak"],
            "ratio_at_20s": m["B2"]["at_20s"] / m["B1"]["at_20s"],
            "passed": not results["B2"]["diverged"]
            and m["B2"]["corner_peak"] > m["B1"]["corner_peak"]
            and m["B2"]["at_20s"] >= 1.5 * m["B1"]["at_20s"],
        }
    if "B3" in m:
        out["B3"] = {
            "condition": "formation breaks: d_P(20) > 2 m or d_P growing over the last 5 s",
            "at_20s": m["B3"]["at_20s"],
            "passed": m["B3"]["at_20s"] > 2.0 or m["B3"]["growth_last_5s"] > 0,
        }
    if "B4" in m:
        out["B4"] = {
            "condition": "d_P decreasing over 10-20 s; d_P(20) < 0.1 m; d_P(25) < 0.05 m",
            "at_20s": m["B4"]["at_20s"],
            "at_25s": m["B4"]["at_25s"],
            "passed": m["B4"]["decreasing_10_to_20s"]
            and m["B4"]["at_20s"] < 0.1
            and m["B4"]["at_25s"] < 0.05,
        }
    return out
