"""Frame time of the software renderer (issue: rendering, 'Speed': ≤ 10 ms per 600×600 frame).

Usage: python benchmarks/render.py [--frames 100] [--width 600] [--height 600] [--json]

Runs paper_b_mu07 with two ice patches on the path (so the μ-map is drawn) under leader_io and
lpsi_io, renders one frame every 40 control steps (25 fps of simulated time at 1 kHz) with each
camera ("follow": background redrawn every frame; "fit": cached background), and prints the
median and 90th percentile of ``Renderer.frame`` over ``--frames`` frames (simulation excluded).
With --json the last line is one JSON object with the figures.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import baselines
from baselines.rollout import rollout
from formation_env import presets
from formation_env.render import Renderer
from formation_env.scenario import Friction, FrictionPatch

EVERY = 40  # control steps per frame: 25 fps at control_dt = 1 ms


def _scenario():
    patches = (
        FrictionPatch(shape="disc", center=(6.0, 0.0), size=(3.0,), mu=0.2),
        FrictionPatch(shape="rectangle", center=(10.0, 20.0), size=(4.0, 5.0), mu=0.4),
    )
    return presets.get("paper_b_mu07").replace(friction=Friction(mu=0.7, patches=patches))


def frame_times(view: str, frames: int, width: int, height: int) -> list[float]:
    """Seconds per ``Renderer.frame`` call for ``frames`` frames of a rollout."""
    scenario = _scenario()
    renderer = Renderer(scenario, width=width, height=height, view=view)
    times: list[float] = []

    def hook(_view, sim) -> None:
        if int(sim.steps[0]) % EVERY == 0:
            start = time.perf_counter()
            renderer.frame(sim)
            times.append(time.perf_counter() - start)

    rollout(
        scenario,
        baselines.make(scenario.leader_policy, scenario=scenario),
        baselines.make("lpsi_io"),
        steps=frames * EVERY,
        hook=hook,
    )
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100, help="frames per camera (>= 50)")
    parser.add_argument("--width", type=int, default=600)
    parser.add_argument("--height", type=int, default=600)
    parser.add_argument("--json", action="store_true", help="also print one JSON line")
    args = parser.parse_args()
    frames = max(args.frames, 50)
    print(f"{platform.processor() or platform.machine()}, {args.width}x{args.height}, "
          f"{frames} frames per camera")  # fmt: skip
    results = {}
    for view in ("follow", "fit"):
        times = sorted(frame_times(view, frames, args.width, args.height))
        median = statistics.median(times) * 1e3
        p90 = times[int(0.9 * (len(times) - 1))] * 1e3
        results[view] = {"median_ms": round(median, 3), "p90_ms": round(p90, 3)}
        print(f"{view:7s} median {median:6.2f} ms/frame   p90 {p90:6.2f} ms   (bar: 10 ms)")
    if args.json:
        print(json.dumps({"frames": frames, "width": args.width, "height": args.height, **results}))


if __name__ == "__main__":
    main()
