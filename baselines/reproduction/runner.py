"""``formation reproduce``: run the reference experiments in parallel processes, then write
results.json, the figures and a markdown table to the output folder."""

from __future__ import annotations

import json
import multiprocessing
import os
import queue
import time
from concurrent.futures import ProcessPoolExecutor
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
    with (
        ProcessPoolExecutor(max_workers=jobs) as pool,
        tqdm(total=total, unit="step", unit_scale=True, desc=desc, mininterval=2.0) as bar,
    ):
        futures = [
            pool.submit(_run_one, paper, key, progress_queue) for key, (paper, _) in plan.items()
        ]
        while any(not f.done() for f in futures) or not progress_queue.empty():
            try:
                bar.update(progress_queue.get(timeout=0.2))
                if cold:
                    bar.set_description("reproduce", refresh=False)
                    cold = False
            except queue.Empty:
                pass
        for future in futures:
            key, result = future.result()
            raw[key] = result
    manager.shutdown()
    results = _assemble(papers, raw)
    results["wall_seconds"] = time.perf_counter() - start
    _write(results, out_dir)
    return results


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
    from baselines.reproduction.figures import plot_paper_b

    figures = []
    if "B1" in results:
        figures += plot_paper_b(results, out_dir)
    if "A1" in results:
        from baselines.reproduction import paper_a

        figures += paper_a.plot_paper_a(results, out_dir)
    results["figures"] = [Path(f).name for f in figures]
    (out_dir / "results.json").write_text(json.dumps(results))
    (out_dir / "results.md").write_text(table.markdown(results))
