"""The leader's path queries, numpy against compiled (docs/paths.md, "Speed").

Usage: python benchmarks/paths.py [--repeats 5] [--points 4096]

For each built-in path kind and for the out_of_family family (every kind, one path per
formation): the closest-point frame a path-following leader reads (``PathPool.query`` after the
switch rule, numpy; ``PathPool.frame``, compiled) and the time reference a tracking leader reads
(``PathPool.reference``, numpy; ``PathPool.reference_array``, compiled), at --points points
(path samples plus Gaussian noise of 1.5 m) and at one point (batch 1). Medians of --repeats
runs of best-of-20 timings, in µs per call.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from formation_env import paths, presets

KINDS = {
    "l_shape": [{"name": "l_shape"}],
    "straight": [{"name": "straight"}],
    "circle": [{"name": "circle"}],
    "sinusoid": [{"name": "sinusoid"}],
    "figure_eight": [{"name": "figure_eight"}],
    "random_spline": [{"name": "random_spline"}],
    "out_of_family": list(presets.OUT_OF_FAMILY_PATHS),
}


def _best(call, runs: int = 20) -> float:
    best = np.inf
    for _ in range(runs):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best * 1e6


def _calls(specs: list, count: int, rng: np.random.Generator) -> dict:
    pool = paths.PathPool(specs)
    index = rng.integers(0, len(specs), count)
    samples = [p.sample(200) for p in pool.paths]
    points = np.array([samples[k][rng.integers(0, 200)] for k in index])
    points += rng.normal(0.0, 1.5, points.shape)
    segment = pool.query(points, index=index).segment
    times = rng.uniform(0.0, 60.0, count)

    def numpy_frame():
        pool.query(points, pool.advance(points, segment, index), index)

    return {
        "frame numpy": numpy_frame,
        "frame compiled": lambda: pool.frame(points, segment, index),
        "reference numpy": lambda: pool.reference(times, index),
        "reference compiled": lambda: pool.reference_array(times, index),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--points", type=int, default=4096)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    columns = None
    for name, specs in KINDS.items():
        row = {}
        for count in (args.points, 1):
            calls = _calls(specs, count, rng)
            for label, call in calls.items():
                call()  # compile, build the search index
                row[f"{label} ({count})"] = statistics.median(
                    _best(call) for _ in range(args.repeats)
                )
        if columns is None:
            columns = list(row)
            print("| path | " + " | ".join(columns) + " |")
            print("|---" * (len(columns) + 1) + "|")
        print(f"| `{name}` | " + " | ".join(f"{row[c]:,.1f}" for c in columns) + " |", flush=True)


if __name__ == "__main__":
    main()
