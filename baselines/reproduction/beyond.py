"""Beyond the papers: the slip-sensitive law with estimated slip and μ, and with the robust
outer loop, against the other follower laws on held-out episodes, with the model the laws are
told exact and mismatched, each behind the scripted leader and behind the traction-aware
speed governor (docs/beyond.md, docs/estimation.md, docs/sliding_mode.md).

    formation reproduce beyond --out results/beyond
    python -m baselines.reproduction.beyond --episodes 128      (the table only)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

import baselines
from formation_env import get_scenario
from formation_env.controller_model import ControllerModel

POLICIES: dict[str, dict[str, Any]] = {
    "lpsi_io": {},
    "lpsi_kinematic": {},
    "lpsi_slip": {},
    "lpsi_slip_estimated": {},
    "lpsi_slip_robust": {},
    "lpsi_slip_robust (estimated)": {"estimated": True},
}
LEADERS = {"leader_io": "scripted", "leader_speed_governor": "governor"}
"""The leader laws of the table: the scenario's own and the speed governor wrapping it."""
MISMATCH = ControllerModel(mass_scale=1.2, inertia_scale=1.2, mu_scale=1.25)
"""The laws are told a robot 20 % heavier and ground 25 % grippier than they are."""


def _law(label: str):
    return baselines.make(label.split(" ")[0], **POLICIES[label])


def run(episodes: int = 128, seed: int = 20000, scenario: str = "held_out") -> list[dict]:
    """One row per (model told, leader, policy): mean ± 95 % CI of the time-averaged d_P, the
    broken share and the time the leader lost on its path (the desired speed × the episode
    length less its progress, over the desired speed), over all episodes and over those with
    μ ≤ 0.4."""
    from train.evaluate import mean_ci, proportion_ci, run_episodes

    if not 2 <= episodes <= 100_000:
        raise ValueError(
            f"beyond: episodes = {episodes!r} is outside the allowed range [2, 100000]"
        )
    base = get_scenario(scenario)
    rows = []
    for told, model in (("exact", ControllerModel()), ("mismatched", MISMATCH)):
        for leader, short in LEADERS.items():
            case = base.replace(controller_model=model, leader_policy=leader)
            for label in POLICIES:
                start = time.perf_counter()
                metrics = run_episodes(_law(label), case, episodes, seed)
                speed = metrics["nominal_progress"] / case.episode_length
                lost = (metrics["nominal_progress"] - metrics["leader_progress"]) / speed
                slippery = metrics["mu"] <= 0.4
                row = {"model": told, "leader": short, "policy": label,
                       "seconds": time.perf_counter() - start}  # fmt: skip
                for part, mask in (("all", np.ones_like(slippery)), ("mu<=0.4", slippery)):
                    row[part] = {
                        "procrustes": mean_ci(metrics["procrustes_mean"][mask]),
                        "broken": proportion_ci(metrics["broken"][mask]),
                        "time_lost": mean_ci(lost[mask]),
                    }
                rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| model told | leader | policy | mean d_P (m), all μ | broken, all μ | time lost (s), "
        "all μ | mean d_P (m), μ ≤ 0.4 | broken, μ ≤ 0.4 | time lost (s), μ ≤ 0.4 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        cells = [row["model"], row["leader"], row["policy"]]
        for part in ("all", "mu<=0.4"):
            p, b, t = row[part]["procrustes"], row[part]["broken"], row[part]["time_lost"]
            cells.append(f"{p['mean']:.3f} ± {p['ci']:.3f}")
            cells.append(f"{100 * b['mean']:.0f} % ({100 * b['low']:.0f}–{100 * b['high']:.0f})")
            cells.append(f"{t['mean']:.1f} ± {t['ci']:.1f}")
        lines.append("| " + " | ".join(cells) + " |")
    n = rows[0]["all"]["procrustes"]["n"]
    m = rows[0]["mu<=0.4"]["procrustes"]["n"]
    lines.append(f"\n{n} episodes ({m} with μ ≤ 0.4); ± is the 95 % Student-t half-width, the "
                 "brackets the 95 % Wilson interval. Time lost: how much longer than at its "
                 "desired speed the leader needs for the path it covered.")  # fmt: skip
    return "\n".join(lines)


def reproduce(out_dir: Path, episodes: int = 128, seed: int = 20000) -> list[dict]:
    """Run the table and draw the figures of docs/beyond.md into ``out_dir``: beyond.md,
    beyond.json and the PNG files."""
    from baselines.reproduction import figures_beyond

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = run(episodes, seed)
    (out_dir / "beyond.md").write_text(table(rows) + "\n")
    (out_dir / "beyond.json").write_text(json.dumps(rows, indent=1))
    figures_beyond.diagnosis(out_dir)
    figures_beyond.estimator_traces(out_dir)
    figures_beyond.estimator_error_vs_mu(out_dir)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=128)
    parser.add_argument("--seed", type=int, default=20000)
    parser.add_argument("--scenario", default="held_out")
    args = parser.parse_args(argv)
    rows = run(args.episodes, args.seed, args.scenario)
    print(table(rows))
    print("seconds per policy:", ", ".join(f"{r['seconds']:.1f}" for r in rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
