"""Throughput of the compiled batched core (issue: simulation core, 'Speed').

Usage: python benchmarks/core.py [--repeats 5] [--json]

For each plant (leader + 2 followers, physics 1 ms, control 20 ms; "slip_fast" is the slip plant
with SimParams.fast_rhs) it times ``BatchSim.step`` at batch 1 and batch 4096 and prints the
median of ``--repeats`` runs: control steps/s, robot control steps/s (robots × steps per
second), robot substeps/s and ns per RHS evaluation (RK4: 4 per substep; the kinematic plant
integrates exactly, one arc per control step). Also the import
time with a warm numba cache and the first-compile time (in a fresh cache directory).
With --json the last line is one JSON object with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from formation_env import BatchSim, SimParams, get_scenario

PLANTS = {
    "slip": "paper_b_mu07",
    "slip_fast": "paper_b_mu07",  # SimParams.fast_rhs (opt-in approximate RHS)
    "rigid": "paper_b_no_slip",
    "kinematic": "paper_a_case1",
}


def _scenario(plant: str):
    base = get_scenario(PLANTS[plant])
    if plant == "slip_fast":
        return base.replace(sim=SimParams(physics_dt=1e-3, control_dt=0.02, fast_rhs=True))
    if plant == "kinematic":
        base = base.replace(parents=(0, 0), desired_distance=(3.0, 3.0), desired_bearing=(0.5, 0.5),
                            follower_start=base.follower_start[:2])  # fmt: skip
    return base.replace(sim=SimParams(physics_dt=1e-3, control_dt=0.02))


def _time_steps(plant: str, batch: int, seconds: float) -> float:
    """Control steps per second of BatchSim.step over about ``seconds`` of wall time."""
    scenario = _scenario(plant)
    sim = BatchSim(scenario, batch_size=batch, seed=0)
    rng = np.random.default_rng(0)
    if plant == "kinematic":
        actions = np.stack([rng.uniform(0, 1, (batch, 3)), rng.uniform(-0.5, 0.5, (batch, 3))], -1)
    else:
        actions = rng.uniform(-0.3, 0.3, (batch, scenario.num_robots, 2))
    sim.step(actions)  # compile / load from cache
    count, start = 0, time.perf_counter()
    while True:
        actions = -actions  # zero-mean torques: the robots neither stop nor run away
        sim.step(actions)
        count += 1
        elapsed = time.perf_counter() - start
        if elapsed > seconds and count >= 5:
            break
    if sim.diverged.any():
        print(
            f"warning: {plant} b{batch}: {sim.diverged.sum()} formations diverged", file=sys.stderr
        )
    return count / elapsed


def _subprocess_seconds(code: str, env: dict[str, str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=1.0, help="wall time per timed run")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    results: dict[str, float] = {}
    substeps = 20
    for plant in ("slip", "slip_fast", "rigid", "kinematic"):
        robots = 3
        for batch in (1, 4096):
            runs = [_time_steps(plant, batch, args.seconds) for _ in range(args.repeats)]
            steps = statistics.median(runs)
            robot_steps = steps * batch * robots
            key = f"{plant}_b{batch}"
            results[f"{key}_steps_per_s"] = steps
            results[f"{key}_robot_steps_per_s"] = robot_steps
            line = f"{plant:9s} batch {batch:5d}: {steps:10,.0f} steps/s"
            line += f" {robot_steps:12,.0f} robot-steps/s"
            if plant == "kinematic":
                line += " (exact arcs, no substeps)"
            else:
                substep_rate = robot_steps * substeps
                ns_rhs = 1e9 / (substep_rate * 4)
                results[f"{key}_robot_substeps_per_s"] = substep_rate
                results[f"{key}_ns_per_rhs"] = ns_rhs
                line += f" {substep_rate:13,.0f} robot-substeps/s {ns_rhs:6.1f} ns/RHS"
            print(line + f"   (median of {args.repeats}; runs {min(runs):,.0f}..{max(runs):,.0f})")
    results["slip_ns_per_rhs"] = results["slip_b4096_ns_per_rhs"]

    env = dict(os.environ)
    warm = [_subprocess_seconds("import formation_env", env) for _ in range(args.repeats)]
    results["import_seconds"] = statistics.median(warm)
    with tempfile.TemporaryDirectory() as cache:
        cold_env = dict(env, NUMBA_CACHE_DIR=cache)
        code = (
            "import time, numpy as np; from formation_env import BatchSim, get_scenario\n"
            "t = time.perf_counter()\n"
            "for name in ('paper_b_mu07', 'paper_b_no_slip'):\n"
            "    for b in (1, 64):\n"
            "        BatchSim(get_scenario(name), batch_size=b).step(np.zeros((b, 3, 2)))\n"
            "BatchSim(get_scenario('paper_a_case1')).step(np.zeros((1, 4, 2)))\n"
            "print(f'{time.perf_counter() - t:.2f}')"
        )
        out = subprocess.run([sys.executable, "-c", code], env=cold_env, check=True,
                             capture_output=True, text=True)  # fmt: skip
        results["first_compile_seconds"] = float(out.stdout.strip())
    print(f"import formation_env (warm cache): {results['import_seconds']:.2f} s (median)")
    print(f"first compile of all kernels: {results['first_compile_seconds']:.1f} s")
    if args.json:
        print(json.dumps({k: round(v, 3) for k, v in results.items()}))


if __name__ == "__main__":
    main()
