"""Batched evaluation of follower policies (baselines by name, trained models by path).

Every policy runs the SAME episodes (same seed → same μ, leader paths, speeds, masses and
starts): one BatchSim of ``episodes`` formations per policy, for the full episode length, with
the scenario's scripted leader. Per episode:

- ``procrustes_mean``: time average of d_P over the episode, where a formation whose episode
  TERMINATED (the environment's rules: d_P above the scenario's formation_broken_distance D, a
  collision, or a numerical divergence) counts as D from that step on (the environment ends
  the episode there);
- ``procrustes_final``: d_P at the end (D if broken);
- ``rms_distance_error``, ``rms_bearing_error``: RMS of e_l (m), e_ψ (rad) over the followers
  and the steps before the break;
- ``effort``: mean ‖u‖² of the normalised commands (τ/τ_max or (v/v_max, ω/ω_max)) before
  the break;
- ``reward``: the environment's reward (default weights), mean over the followers, summed up
  to and including the step the episode terminates on (which carries the termination penalty
  for the steps left) and divided by the episode length;
- ``broken``: 1 if the episode terminated: the formation broke, robots collided (where the
  scenario sets a collision radius) or the simulation diverged — the environment's rules.
Summaries are mean ± 95% CI (Student t over episodes; Wilson interval for the broken share).
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

import agents
from baselines.base import Policy
from formation_env import reward as reward_module
from formation_env.dynamics.kernel import PARALLEL_MIN_BATCH
from formation_env.episode import EnvConfig, FormationEpisodes
from formation_env.observe import formation_view
from formation_env.presets import get as get_scenario
from formation_env.scenario import Scenario
from train.kernel_threads import kernel_threads, set_kernel_threads, torch_threads

METRICS = (
    "procrustes_mean",
    "procrustes_final",
    "rms_distance_error",
    "rms_bearing_error",
    "effort",
    "reward",
    "broken",
)
MU_BINS = ((0.0, 0.4), (0.4, 0.6), (0.6, math.inf))
"""Per-μ breakdown: slippery (μ ≤ 0.4), medium, grippy."""

_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # fmt: skip


def t_quantile(dof: int) -> float:
    """Two-sided 95% Student t critical value (table to 30, then 1.96 + 2.5/dof, < 0.1% off)."""
    return _T975[dof - 1] if dof <= 30 else 1.96 + 2.5 / dof


def mean_ci(values: np.ndarray) -> dict[str, float]:
    """Mean and 95% confidence half-width (Student t); half-width 0 for one value."""
    values = np.asarray(values, dtype=float)
    n = values.size
    mean = float(values.mean())
    half = 0.0 if n < 2 else t_quantile(n - 1) * float(values.std(ddof=1)) / math.sqrt(n)
    return {"mean": mean, "ci": half, "n": n}


def proportion_ci(flags: np.ndarray) -> dict[str, float]:
    """Share of True and its 95% Wilson interval."""
    flags = np.asarray(flags, dtype=float)
    n, z = flags.size, 1.96
    p = float(flags.mean())
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return {"mean": p, "low": max(0.0, centre - half), "high": min(1.0, centre + half), "n": n}


def run_episodes(
    policy: Policy,
    scenario: Scenario,
    episodes: int,
    seed: int,
    progress: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Per-episode metrics (see the module docstring) plus ``mu`` (N,), ``procrustes``
    (T, N) float32, the capped d_P time series, and ``leader_progress`` (N,): how far along its
    path (m of arc length) the leader's look-ahead point moved from its start, beside
    ``nominal_progress`` (N,), its desired speed × the episode length (a speed governor's
    cost).

    The episodes are stepped by the environment's own batched episode primitive
    (:class:`formation_env.episode.FormationEpisodes`, the one every face uses), so the
    reward, the termination rules (formation broken, collision, divergence) and the errors are
    the env's, computed once. Episode k of ``seed`` is formation k of
    ``BatchSim(scenario, episodes, seed=seed)``."""
    policy.check_plant(scenario.plant, scenario.name)
    run = FormationEpisodes(scenario, episodes, EnvConfig(action_type=policy.action_type))
    run.reset(simulator_seed=seed)
    policy.reset(run.view)
    pool = scenario.make_path_pool()
    start = _leader_arc(pool, run.sim)
    scale = run.action_scale
    limit = scenario.formation_broken_distance
    cap = reward_module.BROKEN_DISTANCE_WHEN_OFF if limit is None else limit
    steps = scenario.max_steps
    alive = np.ones(episodes, dtype=bool)
    lived = np.zeros(episodes)
    sums = {k: np.zeros(episodes) for k in ("distance", "bearing", "effort", "reward")}
    series = np.empty((steps, episodes), dtype=np.float32)
    for k in range(steps):
        actions = np.clip(policy.act(run.view) / scale, -1.0, 1.0)  # as the env applies them
        result = run.step(actions)
        info = result.info
        # the env's reward counts up to and including the step an episode terminates on
        # (that step carries the termination penalty for the steps left)
        sums["reward"] += np.where(alive, result.rewards.mean(axis=1), 0.0)
        alive &= ~result.terminated
        distortion = info["procrustes"]
        series[k] = np.where(alive, np.minimum(distortion, 1e6), cap)
        e_l, e_psi = info["distance_error"], info["bearing_error"]
        for name, value in (
            ("distance", (e_l**2).mean(axis=1)),
            ("bearing", (e_psi**2).mean(axis=1)),
            ("effort", np.sum(actions**2, axis=-1).mean(axis=1)),
        ):
            sums[name] += np.where(alive, np.nan_to_num(value, nan=0.0), 0.0)
        lived += alive
        if progress is not None:
            progress(1)
    counted = np.maximum(lived, 1)
    return {
        "procrustes_mean": series.mean(axis=0).astype(float),
        "procrustes_final": series[-1].astype(float),
        "rms_distance_error": np.sqrt(sums["distance"] / counted),
        "rms_bearing_error": np.sqrt(sums["bearing"] / counted),
        "effort": sums["effort"] / counted,
        "reward": sums["reward"] / steps,
        "broken": (~alive).astype(float),
        "mu": run.sim.base_mu.copy(),
        "procrustes": series,
        "leader_progress": _leader_arc(pool, run.sim) - start,
        "nominal_progress": run.sim.leader_speed * steps * scenario.sim.control_dt,
    }


def _leader_arc(pool: Any, sim: Any) -> np.ndarray:
    """(B,) arc length of the closest point of each leader's path to its true look-ahead point
    (the view may carry the scenario's sensor noise)."""
    truth = formation_view(sim)
    query = pool.query(truth.look_ahead[:, 0], None, sim.path_index)
    return np.asarray(query.arc_length, dtype=float)


def summarize(metrics: dict[str, np.ndarray]) -> dict[str, Any]:
    """Mean ± CI of every metric, and the same per μ bin."""

    def table(mask: np.ndarray) -> dict[str, Any]:
        return {
            name: (proportion_ci if name == "broken" else mean_ci)(metrics[name][mask])
            for name in METRICS
        }

    out: dict[str, Any] = {"all": table(np.ones_like(metrics["mu"], dtype=bool)), "by_mu": {}}
    for low, high in MU_BINS:
        mask = (metrics["mu"] > low) & (metrics["mu"] <= high)
        if mask.any():
            out["by_mu"][f"{low:g}-{high:g}"] = table(mask)
    return out


def evaluate(
    policies: Sequence[str | Policy],
    scenario: str | Scenario = "held_out",
    episodes: int = 64,
    seed: int = 20_000,
    progress: bool = True,
    jobs: int = 1,
) -> dict[str, Any]:
    """Evaluate each policy (a baseline name, a saved model's .zip path, or a Policy) on the
    same ``episodes`` episodes of ``scenario``. Returns a JSON-ready dict (``summary`` per
    policy) and, under ``"raw"``, the per-episode arrays (for figures).

    ``jobs`` > 1: the baselines named by string run in up to ``jobs`` worker processes while
    this process loads and runs the saved models and Policy objects (the same episodes, the
    same numbers: each policy's run is independent and deterministic)."""
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes = {episodes!r} must be a positive integer")
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ValueError(f"jobs = {jobs!r} must be a positive integer")
    base = get_scenario(scenario) if isinstance(scenario, str) else scenario
    labels = [p if isinstance(p, str) else p.name for p in policies]
    if len(set(labels)) != len(labels):
        raise ValueError(f"policies must be distinct, got {labels}")
    # baselines by name and Policy objects are checked at once, saved models' files found
    # (fail before anything runs); the models load below, while the workers (if any) already
    # run the baselines
    models = [p for p in policies if isinstance(p, str) and agents.is_model_path(p)]
    for path in models:
        agents.saved_model_file(path)
    ready = {label: agents.resolve(p) if isinstance(p, str) else p
             for label, p in zip(labels, policies, strict=True) if p not in models}  # fmt: skip
    _check(ready, base, seed)
    remote = {p for p in policies if isinstance(p, str) and p not in models} if jobs > 1 else set()
    if len(remote) == len(policies) == 1:  # one baseline alone: a worker would only add its start
        remote = set()
    bar, early, lock = None, [0], threading.Lock()

    def update(steps: int) -> None:  # the workers' progress arrives on another thread
        with lock:
            if bar is None:  # before the bar exists (it starts after the workers)
                early[0] += steps
            else:
                bar.update(steps)

    raw: dict[str, dict[str, np.ndarray]] = {}
    try:
        # the workers start first: a fork (start_method) needs a process with one thread, and
        # tqdm's bar starts a monitor thread
        with _Workers(remote, base, episodes, seed, jobs, update if progress else None) as workers:
            if progress:
                with lock:
                    bar = _bar(len(policies) * base.max_steps)
                    bar.update(early[0])
            loaded = {path: agents.resolve(path) for path in models}
            _check(loaded, base, seed)
            resolved = {**ready, **loaded}
            # the cores are the workers' too (a batch that runs the threaded kernel only: its
            # threads' start would make a later call's workers spawn, see start_method)
            threaded = bool(remote) and episodes >= PARALLEL_MIN_BATCH
            # a saved model's PyTorch too: one thread while the workers run
            with kernel_threads(1 if threaded else None), torch_threads(1 if remote else None):
                for label in labels:
                    if label not in remote:
                        raw[label] = run_episodes(resolved[label], base, episodes, seed,
                                                  update if progress else None)  # fmt: skip
            raw.update(workers.results())
    finally:
        if bar is not None:
            bar.close()
    raw = {label: raw[label] for label in labels}
    return {
        "scenario": base.name,
        "episodes": episodes,
        "seed": seed,
        "control_dt": base.sim.control_dt,
        "policies": labels,
        "summary": {label: summarize(metrics) for label, metrics in raw.items()},
        "raw": raw,
    }


def _bar(total: int) -> Any:
    """evaluate's progress bar, without tqdm's monitor thread (it would outlive the bar and
    make the next call's workers spawn: :func:`start_method`)."""
    from tqdm.auto import tqdm

    interval = tqdm.monitor_interval
    tqdm.monitor_interval = 0
    try:
        return tqdm(total=total, desc="evaluate", unit="step")
    finally:
        tqdm.monitor_interval = interval


def _check(resolved: dict[str, Policy], base: Scenario, seed: int) -> None:
    for label, policy in resolved.items():
        policy.check_role("followers", label)
        policy.check_plant(base.plant, base.name)
    for label, policy in resolved.items():
        selected = getattr(policy, "metadata", {}).get("eval_seed")
        if selected is not None and selected == seed:
            warnings.warn(
                f"{label} was selected (best checkpoint) on episodes of seed {seed}: scoring it "
                "on the same episodes overstates it; pass another --seed",
                stacklevel=3,
            )


def _run_named(name: str, scenario: Scenario, episodes: int, seed: int) -> tuple:
    """(in a worker) :func:`run_episodes` of the baseline ``name``, its progress to the
    worker's queue; the metrics and the warnings it gave (the main process warns them
    again)."""
    queue, count = _PROGRESS, 0

    def progress(steps: int) -> None:
        nonlocal count
        count += steps
        if count >= 100:
            queue.put(count)
            count = 0

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        metrics = run_episodes(agents.resolve(name), scenario, episodes, seed, progress)
    queue.put(count)
    return metrics, [(str(w.message), w.category) for w in caught]


_PROGRESS: Any = None
"""(in a worker) the queue its progress goes to (:func:`_start_worker`)."""


def _start_worker(progress: Any) -> None:
    """Each worker is one of the parallel parts: its kernel runs on one thread; ``progress``
    is the queue of its steps (inherited at the worker's start)."""
    global _PROGRESS
    _PROGRESS = progress
    set_kernel_threads(1)


def start_method() -> str:
    """How evaluate's workers start: ``"fork"`` (they inherit this process's imports, ~1 s
    each saved) where that is safe — Linux, one thread in this process, no torch imported and
    numba's threading layer not started (a fork of a process whose OpenMP threads ran kills the
    child) — else ``"spawn"`` (a fresh interpreter)."""
    import sys
    import threading

    from numba.np.ufunc import parallel

    safe = (
        sys.platform.startswith("linux")
        and threading.active_count() == 1
        and "torch" not in sys.modules
        and not getattr(parallel, "_is_initialized", True)
    )
    return "fork" if safe else "spawn"


class _Workers:
    """The named baselines ``remote`` run in worker processes (forked where that is safe,
    else spawned: :func:`start_method`) from entering the block; their progress feeds
    ``update`` from a thread; :meth:`results` waits for their metrics. Leaving on an error
    stops them at once."""

    def __init__(self, remote: set[str], scenario: Scenario, episodes: int, seed: int,
                 jobs: int, update: Callable[[int], None] | None) -> None:  # fmt: skip
        self.remote, self.update = sorted(remote), update
        self.arguments = (scenario, episodes, seed)
        self.jobs = min(jobs, len(remote))
        self.futures: dict[str, Any] = {}

    def __enter__(self) -> _Workers:
        if not self.remote:
            return self
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        context = multiprocessing.get_context(start_method())
        self.queue = context.Queue()
        self.pool = ProcessPoolExecutor(
            self.jobs, mp_context=context, initializer=_start_worker, initargs=(self.queue,)
        )
        for name in self.remote:
            self.futures[name] = self.pool.submit(_run_named, name, *self.arguments)
        self.pumping = threading.Event()
        self.pump = threading.Thread(target=self._pump, daemon=True)
        self.pump.start()
        return self

    def _pump(self) -> None:
        import queue

        while not self.pumping.is_set():
            try:
                steps = self.queue.get(timeout=0.1)
            except (queue.Empty, OSError, EOFError):
                continue
            if self.update is not None:
                self.update(steps)

    def results(self) -> dict[str, dict[str, np.ndarray]]:
        out = {}
        for name, future in self.futures.items():
            out[name], caught = future.result()
            for message, category in caught:
                warnings.warn(message, category, stacklevel=4)
        return out

    def __exit__(self, error_type: Any, *error: Any) -> None:
        if not self.remote:
            return
        if error_type is not None:  # do not wait for the running baselines
            for process in list(getattr(self.pool, "_processes", {}).values()):
                process.terminate()
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.pumping.set()
        self.pump.join()
        while self.update is not None and not self.queue.empty():  # the last reports
            self.update(self.queue.get())
        self.queue.close()
