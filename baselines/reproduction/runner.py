"""``formation reproduce``: run the reference experiments in parallel processes, then write
results.json, the figures and a markdown table to the output folder."""

from __future__ import annotations

import json
import multiprocessing
import os
import queue
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tqdm import tqdm

PAPERS = ("paper-a", "paper-b")
REPORT_EVERY = 500
"""Control steps between progress reports from a worker."""
COMPILING = (
    "compiling the simulator for this machine (first run only, or after a source change; "
    "about 45 s on 2 cores)"
)


def _experiments(paper: str) -> dict[str, tuple[str, int]]:
    """Experiment id → (paper, control steps), for the progress bar."""
    if paper == "paper-b":
        from baselines.reproduction import paper_b

        return {key: (paper, 25_000) for key in paper_b.EXPERIMENTS}
    from baselines.reproduction import paper_a

    return {key: (paper, steps) for key, steps in paper_a.JOBS.items()}


def _run_one(paper: str, key: str, progress_queue: Any) -> tuple[str, dict[str, Any]]:
    count = 0

    def progress(steps: int) -> None:
        nonlocal count
        count += steps
        if count >= REPORT_EVERY:
            progress_queue.put(count)
            count = 0

    if paper == "paper-b":
        from baselines.reproduction import paper_b

        result = paper_b.run_experiment(key, progress=progress)
    else:
        from baselines.reproduction import paper_a

        result = paper_a.run_job(key, progress=progress)
    progress_queue.put(count)
    return key, result


def run(papers: list[str], out_dir: Path, jobs: int | None = None) -> dict[str, Any]:
    """Run every experiment of ``papers``; write and return the results."""
    unknown = sorted(set(papers) - set(PAPERS))
    if unknown:
        raise ValueError(f"unknown paper(s) {unknown}; choose from {list(PAPERS)} or 'all'")
    out_dir.mkdir(parents=True, exist_ok=True)
    plan: dict[str, tuple[str, int]] = {}
    for paper in papers:
        plan.update(_experiments(paper))
    jobs = jobs or min(len(plan), os.cpu_count() or 1)
    start = time.perf_counter()
    raw: dict[str, dict[str, Any]] = {}
    manager = multiprocessing.Manager()
    progress_queue = manager.Queue()
    total = sum(steps for _, steps in plan.values())
    from formation_env import cache_guard

    cold = not cache_guard.is_warm()
    if cold:
        print(COMPILING, flush=True)
    desc = "reproduce (compiling first)" if cold else "reproduce"
    with ProcessPoolExecutor(max_workers=jobs) as pool, _shut(manager):
        with tqdm(total=total, unit="step", unit_scale=True, desc=desc, mininterval=2.0) as bar:
            order, warm = list(plan), None
            if cold and papers == ["paper-b"] and jobs > 1:
                # paper B's runs share one kernel: one worker compiles it from the start while
                # the others compile the laws of their runs (B4's, the most, first) and then
                # wait for its cache (formation_env.compiled_call.compile_lock)
                warm = pool.submit(_compile_kernel)
                order = order[::-1]
            futures = {key: pool.submit(_run_one, plan[key][0], key, progress_queue)
                       for key in order}  # fmt: skip
            # a paper's figures are drawn in the workers once its experiments are in
            assembled: dict[str, dict[str, Any]] = {}
            drawing: dict[str, list[Future]] = {}
            waiting = list(papers)
            while any(not f.done() for f in futures.values()) or not progress_queue.empty():
                try:
                    bar.update(progress_queue.get(timeout=0.2))
                    if cold:
                        bar.set_description("reproduce", refresh=False)
                        cold = False
                except queue.Empty:
                    pass
                for paper in [p for p in waiting if _done(plan, futures, p)]:
                    waiting.remove(paper)
                    raw.update(_collect(plan, futures, paper))
                    assembled[paper] = _assemble([paper], raw)
                    drawing[paper] = _submit_figures(pool, paper, assembled[paper], out_dir)
        if warm is not None and warm.exception() is not None:  # the runs compiled it themselves
            warnings.warn(f"compiling the kernel ahead of the runs failed: {warm.exception()!r}",
                          stacklevel=2)  # fmt: skip
        for paper in waiting:  # every experiment is done; raise a worker's error here
            raw.update(_collect(plan, futures, paper))
            assembled[paper] = _assemble([paper], raw)
            drawing[paper] = _submit_figures(pool, paper, assembled[paper], out_dir)
        order = [paper for paper in ("paper-b", "paper-a") if paper in drawing]
        tasks = [future for paper in order for future in drawing[paper]]
        figures = [name for future in tqdm(tasks, desc="figures") for name in future.result()]
    results = {key: value for paper in order for key, value in assembled[paper].items()}
    results["figures"] = [Path(f).name for f in figures]
    results["wall_seconds"] = time.perf_counter() - start
    _write(results, out_dir)
    return results


def _compile_kernel() -> None:
    """(in a worker) Compile the physics kernel of paper B's runs (one control step of B2)."""
    import numpy as np

    from formation_env import get_scenario
    from formation_env.sim import BatchSim

    scenario = get_scenario("paper_b_mu07")
    sim = BatchSim(scenario, 1, seed=0)
    sim.reset()
    sim.step(np.zeros((1, scenario.num_robots, 2)))


@contextmanager
def _shut(manager: Any) -> Iterator[None]:
    """The progress queue's manager process ends with the block, an error included."""
    try:
        yield
    finally:
        manager.shutdown()


def _done(plan: dict[str, tuple[str, int]], futures: dict[str, Future], paper: str) -> bool:
    return all(futures[key].done() for key, (owner, _) in plan.items() if owner == paper)


def _collect(plan: dict[str, tuple[str, int]], futures: dict[str, Future], paper: str) -> dict:
    """The results of ``paper``'s experiments (a worker's exception is raised here)."""
    out = {}
    for key, (owner, _) in plan.items():
        if owner == paper:
            done_key, result = futures[key].result()
            out[done_key] = result
    return out


def _submit_figures(pool: ProcessPoolExecutor, paper: str, results: dict, out_dir: Path) -> list:
    """Paper B's figures as one task, paper A's one task per figure (the workers draw them)."""
    if paper == "paper-b":
        return [pool.submit(_draw, paper, results, out_dir, None)]
    from baselines.reproduction import figures_a

    tasks = []
    for name in figures_a.figure_names(results):
        needed = {name.split("_", 1)[0]: results[name.split("_", 1)[0]]}
        tasks.append(pool.submit(_draw, paper, needed, out_dir, [name]))
    return tasks


def _draw(paper: str, results: dict, out_dir: Path, names: list[str] | None) -> list[str]:
    """(in a worker) Draw and write figures of ``paper``'s ``results``; their paths."""
    if paper == "paper-b":
        from baselines.reproduction.figures import plot_paper_b

        return [str(path) for path in plot_paper_b(results, out_dir)]
    from baselines.reproduction import figures_a

    return figures_a.plot_paper_a(results, out_dir, names)


def _assemble(papers: list[str], raw: dict[str, dict[str, Any]]) -> dict[str, Any]:
    results: dict[str, Any] = {}
    if "paper-b" in papers:
        from baselines.reproduction import paper_b

        for key in paper_b.EXPERIMENTS:
            results[key] = raw[key]
        results["checks_b"] = paper_b.checks({k: raw[k] for k in paper_b.EXPERIMENTS})
    if "paper-a" in papers:
        from baselines.reproduction import paper_a

        results.update(paper_a.assemble(raw))
    return results


def _write(results: dict[str, Any], out_dir: Path) -> None:
    from baselines.reproduction import table

    (out_dir / "results.json").write_text(json.dumps(results))
    (out_dir / "results.md").write_text(table.markdown(results))
