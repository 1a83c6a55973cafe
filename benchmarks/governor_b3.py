"""Paper B's B3 and B2 behind the traction-aware speed governor (docs/beyond.md §4).

Usage: python benchmarks/governor_b3.py [--seconds 60]

For μ = 0.3 (B3) and μ = 0.7 (B2), slip-unaware followers (``lpsi_io``), the scripted leader
``leader_io`` alone and behind ``leader_speed_governor``: the maximum d_P, d_P at 25 s and at
the end, and the time the leader's look-ahead point needs to reach 40 m along its path (16 s
at the desired 2.5 m/s).
"""

from __future__ import annotations

import argparse

import numpy as np

import baselines
from baselines.rollout import rollout
from formation_env.presets import get


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    print("| scenario | leader | max d_P (m) | d_P at 25 s (m) | d_P at the end (m) "
          "| time to 40 m (s) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for name in ("paper_b_mu03", "paper_b_mu07"):
        scenario = get(name).replace(episode_length=args.seconds)
        pool = scenario.make_path_pool()
        for leader in ("leader_io", "leader_speed_governor"):
            run = rollout(scenario, baselines.make(leader, scenario=scenario),
                          baselines.make("lpsi_io"), seed=0, record_every=100)  # fmt: skip
            points = run.look_ahead[:, 0, 0]
            arc = pool.query(points, None, np.zeros(len(points), np.int64)).arc_length
            arc = arc - arc[0]
            reached = np.flatnonzero(arc >= 40.0)
            when = f"{run.time[reached[0]]:.1f}" if reached.size else "never"
            d = run.procrustes[:, 0]
            at_25 = d[np.searchsorted(run.time, 25.0)]
            print(f"| {name} | {leader} | {d.max():.2f} | {at_25:.2f} | {d[-1]:.2f} | {when} |",
                  flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
