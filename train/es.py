"""Evolution strategies on paired episodes: a residual follower that improves on its baseline.

Why paired episodes (docs/training.md, "Why residual learning failed"): a residual on a
near-optimal law changes an episode's return by a few per cent, while the episodes themselves
(μ, path, speed, start) spread the return by tens of per cent. Measured here, a perturbation
pair's return difference has 8× the variance on independent episodes that it has on the same
ones; an estimate from independent rollouts (PPO's, we propose) is mostly that spread.

Here every perturbation pair θ ± σε is scored on the SAME episodes (common random numbers:
:meth:`formation_env.sim.BatchSim.reset` with ``repeat``), so the difference of the pair's
returns carries the effect of ε and none of the episodes' spread. The estimate (OpenAI-ES,
Salimans et al. 2017, with centred-rank fitness shaping and Adam) is

    g = Σ_i (u(θ + σε_i) − u(θ − σε_i)) ε_i / (2 n σ),

``u`` the centred rank of a member's mean reward per step over its episodes (the env's own
reward, termination penalty included). The policy is an MLP (tanh) whose last layer starts at
zero, so that θ₀ IS the baseline, anchored (net(x) − net(x with the formation errors at 0))
so that it never moves the baseline's equilibrium. Every population member is one block of
formations of one batched simulator per training formation, so a generation is a few batched
runs, split over ``workers`` processes (train/es_workers.py). The result is an exported MLP
(:mod:`agents.exported`, algo ``"es"``) that :func:`agents.load` and ``formation evaluate``
read.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from formation_env.episode import EnvConfig, FormationEpisodes, resolve
from train.kernel_threads import set_kernel_threads

ANCHORED_FIELDS = ("distance_error", "bearing_error", "distance_rate", "bearing_rate")
"""The observation entries that are 0 on the desired formation (its anchor)."""

TRAINING_FORMATIONS: tuple[dict[str, Any], ...] = (
    {},  # the scenario's own V: l_d = 5 m, ψ_d = ±3π/4, starts near the slots
    {"desired_distance": (4.0, 6.0), "desired_bearing": (2.2, -2.7),
     "follower_start": ({"l": 4.0, "psi": 2.2, "heading": 0.0},
                        {"l": 6.0, "psi": -2.7, "heading": 0.0})},
    {"desired_distance": (3.0, 3.0), "desired_bearing": (2.8, -2.8),
     "follower_start": ({"l": 3.0, "psi": 2.8, "heading": 0.0},
                        {"l": 3.0, "psi": -2.8, "heading": 0.0})},
    {"follower_start": ({"x": -6.0, "y": 1.0}, {"x": -1.0, "y": -6.0})},  # far from the slots
)  # fmt: skip
"""The formations the default recipe trains on (Scenario overrides of the training family):
its own V, an asymmetric wide one, a narrow one, and the V started far from its slots. The
learner observes its own l and ψ, so a single formation would let it learn that one shape's
values; out_of_family's formation (l_d 3.5 / 6.5 m, ψ_d 2.6 / −2.0 rad, other starts) is none
of these."""


@dataclass
class ESConfig:
    """What ``formation train --algo es`` does; the defaults are the documented run."""

    scenario: str = "random_ice"
    """Training family (its randomisation draws the episodes): ``random`` with ice discs drawn
    per reset."""
    env: dict[str, Any] = field(
        default_factory=lambda: {
            "action_type": "unicycle",
            "slip_signals": True,
            "residual": "lpsi_kinematic",
            "residual_scale": 0.5,
        }
    )
    """EnvConfig options and Scenario overrides of the training env."""
    formations: tuple[dict[str, Any], ...] = TRAINING_FORMATIONS
    """Sub-families of the training scenario: each entry is a set of Scenario overrides
    (formation shape, starts), scored with ``episodes`` episodes per member; () trains on the
    scenario alone. :data:`TRAINING_FORMATIONS` is the default recipe's."""
    physics_dt: float | None = 0.002
    """The training runs' physics step, s (None: the scenario's). 2 ms instead of the
    families' 1 ms makes a generation 1.6x faster; per held-out episode the time-averaged d_P
    of lpsi_kinematic moves by 0.04 % (median; at most 3.4 mm). Evaluation keeps 1 ms."""
    workers: int = 2
    """Processes scoring the population: this one and ``workers − 1`` others
    (train/es_workers.py), each simulating an equal share of the members on the same
    episodes; the run is bit-for-bit the same. Two on the 2-core machine: 1.57x the
    generations of one, which leaves the second core idle during its serial Python work."""
    paired: bool = True
    """Score every member on the same episodes (common random numbers). False gives every
    member its own episodes: the ablation of docs/training.md ("Why residual PPO failed")."""
    anchored: bool = True
    """The residual vanishes on the desired formation: net(x) − net(x with e_l, e_ψ and their
    rates at 0), so the baseline's equilibrium is kept exactly (a free MLP leaves a steady
    2–4 cm offset there: docs/training.md) and the network shapes the transients only."""
    neighbours: int = 0
    """Observe the k nearest other robots (:func:`formation_env.neighbours.neighbours`; 0:
    not). The saved follower records k and rebuilds the term when it is loaded."""
    episode_length: float = 12.0
    """Seconds per training episode (the scenario's own length if None). The initial offsets'
    transient (≈ 5 s) and the family's corners (10 m, reached within 4–10 s) fall inside."""
    hidden: tuple[int, ...] = (32, 32)
    pairs: int = 16
    """Antithetic pairs per generation (population 2·pairs)."""
    episodes: int = 4
    """Episodes per member, generation and formation (the same for every member)."""
    sigma: float = 0.02
    """Standard deviation of the parameter perturbation."""
    learning_rate: float = 0.01
    """Adam's step on the (rank-shaped) gradient estimate."""
    weight_decay: float = 0.005
    generations: int = 1000
    time_limit_minutes: float | None = 10.0
    """Stop after this many wall-clock minutes (checked every generation)."""
    validation_episodes: int = 16
    """Per formation."""
    validation_every: int = 5
    validation_seed: int = 7_000
    """Seed of the training-family episodes the kept policy is selected on (not held-out)."""
    seed: int = 0
    out: str = "runs/es"
    progress_bar: bool = True

    def __post_init__(self) -> None:
        for name, low in (("pairs", 1), ("episodes", 1), ("generations", 1),
                          ("validation_episodes", 1), ("validation_every", 1)):  # fmt: skip
            value = getattr(self, name)
            if not isinstance(value, int) or value < low:
                raise ValueError(f"ESConfig.{name} = {value!r} must be an integer >= {low}")
        for name in ("sigma", "learning_rate"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"ESConfig.{name} = {value!r} must be a positive number")
        if not (math.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise ValueError(f"ESConfig.weight_decay = {self.weight_decay!r} must be >= 0")
        self.hidden = tuple(self.hidden)
        if not self.hidden or not all(isinstance(h, int) and h >= 1 for h in self.hidden):
            raise ValueError(f"ESConfig.hidden = {self.hidden!r} must be positive layer sizes")
        if isinstance(self.workers, bool) or not (
            isinstance(self.workers, int) and self.workers >= 1
            and (2 * self.pairs) % self.workers == 0
        ):  # fmt: skip
            raise ValueError(
                f"ESConfig.workers = {self.workers!r} must be a positive integer dividing the "
                f"population of 2 x pairs = {2 * self.pairs}"
            )
        if isinstance(self.neighbours, bool) or not (
            isinstance(self.neighbours, int) and 0 <= self.neighbours <= 64
        ):
            raise ValueError(f"ESConfig.neighbours = {self.neighbours!r} must be in [0, 64]")
        for name in ("episode_length", "time_limit_minutes", "physics_dt"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, int | float) and value > 0):
                raise ValueError(f"ESConfig.{name} = {value!r} must be positive (or None)")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ESConfig:
        """Fields by name (an ``algo: es`` key, as a --config file has it, is accepted);
        unknown names raise ``ValueError`` listing the valid ones."""
        data = {k: v for k, v in data.items() if not (k == "algo" and v == "es")}
        valid = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - valid)
        if unknown:
            raise ValueError(f"ESConfig: unknown field(s) {unknown}; valid: {sorted(valid)}")
        if "formations" in data:
            data["formations"] = tuple(dict(f) for f in data["formations"])
        return cls(**data)


class MLPPopulation:
    """Parameter vectors θ (M, P) of one MLP shape, run as M networks at once. With an
    anchor (entries and values), a member's output is net(x) − net(x anchored): zero where
    those entries take those values (:class:`agents.exported.MLPModel`)."""

    def __init__(self, inputs: int, hidden: tuple[int, ...], outputs: int = 2) -> None:
        sizes = [inputs, *hidden, outputs]
        self.shapes = [(sizes[i + 1], sizes[i]) for i in range(len(sizes) - 1)]  # (out, in)
        self.size = sum(o * i + o for o, i in self.shapes)
        self.anchor: tuple[np.ndarray, np.ndarray] | None = None

    def initial(self, rng: np.random.Generator) -> np.ndarray:
        """Hidden layers N(0, 1/fan_in), zero biases, a ZERO output layer (action 0)."""
        parts = []
        for k, (o, i) in enumerate(self.shapes):
            last = k == len(self.shapes) - 1
            parts.append(np.zeros(o * i) if last else rng.normal(0.0, 1.0 / math.sqrt(i), o * i))
            parts.append(np.zeros(o))
        return np.concatenate(parts)

    def layers(self, theta: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(weights (M, out, in), biases (M, out)) per layer of ``theta`` (M, P)."""
        out, start = [], 0
        for o, i in self.shapes:
            w = theta[:, start : start + o * i].reshape(-1, o, i)
            start += o * i
            out.append((w, theta[:, start : start + o]))
            start += o
        return out

    def forward(self, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
        """x (M, N, inputs) → (M, N, outputs): member m's network on its rows."""
        layers = self.layers(theta)
        if self.anchor is None:
            return self._net(layers, x)
        anchored = x.copy()
        anchored[..., self.anchor[0]] = self.anchor[1]
        return self._net(layers, x) - self._net(layers, anchored)

    @staticmethod
    def _net(layers: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> np.ndarray:
        for k, (w, b) in enumerate(layers):
            x = np.matmul(x, w.transpose(0, 2, 1)) + b[:, None, :]
            if k < len(layers) - 1:
                x = np.tanh(x)
        return x

    def export(self, theta: np.ndarray) -> Any:
        """One θ (P,) as an :class:`agents.exported.MLPModel` (deterministic: log σ −20)."""
        from agents.exported import MLPModel

        layers = self.layers(theta[None])
        index, value = self.anchor if self.anchor is not None else (None, None)
        return MLPModel([w[0] for w, _ in layers], [b[0] for _, b in layers],
                        np.full(self.shapes[-1][0], -20.0), anchor_index=index,
                        anchor_value=value)  # fmt: skip


def centred_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks scaled to [−0.5, 0.5] (ties broken by order): robust to a broken episode's
    outsized penalty."""
    ranks = np.empty(values.size)
    ranks[np.argsort(values, kind="stable")] = np.arange(values.size)
    return ranks / max(values.size - 1, 1) - 0.5


class PairedEpisodes:
    """M members × E episodes in one :class:`FormationEpisodes`; member m drives formations
    [m·E, (m+1)·E), and every block holds the same E episodes."""

    def __init__(self, scenario: Any, config: EnvConfig, members: int, episodes: int) -> None:
        self.members, self.episodes = members, episodes
        self.run = FormationEpisodes(scenario, members * episodes, config)
        self.steps = scenario.max_steps
        self.seconds = {"env": 0.0, "policy": 0.0}
        """Wall-clock spent stepping the environment and running the networks."""

    def returns(
        self,
        population: MLPPopulation,
        theta: np.ndarray,
        normalization: tuple[np.ndarray, np.ndarray],
        seed: int,
        record: bool = False,
        paired: bool = True,
    ) -> dict[str, np.ndarray]:
        """Per member: mean reward per step (over episodes and followers; the env's reward
        up to and including a terminating step), the share of its episodes that terminated,
        the time-averaged d_P (D = the broken distance from a terminating step on); with
        ``record``, the observations seen (for their statistics). ``paired=False`` gives every
        member its own episodes instead (benchmarks/paired_signal.py)."""
        run, m, e = self.run, self.members, self.episodes
        observations = run.reset(simulator_seed=seed, repeat=e if paired else None)
        mean, std = normalization
        followers = observations.shape[1]
        alive = np.ones(m * e, dtype=bool)
        reward = np.zeros(m * e)
        distortion = np.zeros(m * e)
        cap = run.scenario.formation_broken_distance or 10.0
        seen = []
        for _ in range(self.steps):
            if record:
                seen.append(observations.reshape(-1, observations.shape[-1]).copy())
            tick = time.perf_counter()
            x = np.clip((observations - mean) / std, -10.0, 10.0).reshape(m, e * followers, -1)
            actions = population.forward(theta, x).reshape(m * e, followers, 2)
            tock = time.perf_counter()
            result = run.step(np.clip(actions, -1.0, 1.0))
            self.seconds["policy"] += tock - tick
            self.seconds["env"] += time.perf_counter() - tock
            reward += np.where(alive, result.rewards.mean(axis=1), 0.0)
            alive &= ~result.terminated
            distortion += np.where(alive, np.minimum(result.info["procrustes"], cap), cap)
            observations = result.observations
        out = {
            "reward": (reward / self.steps).reshape(m, e).mean(axis=1),
            "broken": (~alive).reshape(m, e).mean(axis=1),
            "procrustes": (distortion / self.steps).reshape(m, e).mean(axis=1),
        }
        if record:
            out["observations"] = np.concatenate(seen)
        return out


class Families:
    """One :class:`PairedEpisodes` per training formation; a member's score is the mean over
    them (each family's episodes weigh equally)."""

    def __init__(self, scenarios: list[Any], config: EnvConfig, members: int, episodes: int):
        self.runs = [PairedEpisodes(s, config, members, episodes) for s in scenarios]
        self.steps = self.runs[0].steps
        first = self.runs[0].run
        self.observation_size, self.episodes = first.observation_size, first

    def returns(self, population: MLPPopulation, theta: np.ndarray, normalization: Any,
                seed: int, record: bool = False,
                paired: bool = True) -> dict[str, np.ndarray]:  # fmt: skip
        results = [r.returns(population, theta, normalization, seed + k, record, paired)
                   for k, r in enumerate(self.runs)]  # fmt: skip
        out = {key: np.mean([r[key] for r in results], axis=0)
               for key in ("reward", "broken", "procrustes")}  # fmt: skip
        if record:
            out["observations"] = np.concatenate([r["observations"] for r in results])
        return out


def training_families(config: ESConfig) -> tuple[list[Any], EnvConfig]:
    """The training scenarios (one per formation) and the env options of ``config``."""
    overrides = dict(config.env)
    if config.episode_length is not None:
        overrides["episode_length"] = float(config.episode_length)
    if config.neighbours:
        from formation_env.neighbours import neighbours

        overrides["extra_observations"] = (neighbours(config.neighbours),)
    scenario, env_config = resolve(config.scenario, overrides)
    if config.physics_dt is not None and scenario.plant != "kinematic":
        sim = dataclasses.replace(scenario.sim, physics_dt=float(config.physics_dt))
        scenario = scenario.replace(sim=sim)
    if env_config.residual is None:
        raise ValueError("ESConfig.env must name a residual baseline (env: {residual: NAME})")
    import baselines

    unpairable = {
        "observation_noise": env_config.observation_noise > 0,
        "estimated_mu (its estimator draws sensor noise)": env_config.estimated_mu,
        f"residual {env_config.residual!r} (draws its own sensor noise)": baselines.make(
            env_config.residual
        ).stochastic,
    }
    families = [resolve(scenario, dict(f))[0] for f in config.formations] or [scenario]
    unpairable["the scenario's sensor_noise"] = any(f.sensor_noise.active for f in families)
    refused = [name for name, bad in unpairable.items() if bad]
    if refused:
        raise ValueError(
            f"ESConfig.env: {', '.join(refused)}: the noise is drawn per formation, so the "
            "members of a pair would not meet the same episodes; train such a follower "
            "without it"
        )
    return families, env_config


def train(config: ESConfig) -> dict[str, Any]:
    """Run ES; writes OUT/es_model.npz (+ .policy.json, .normalization.npz; the policy kept on
    the validation episodes), OUT/final_model.npz, OUT/evaluations.json, OUT/summary.json."""
    from agents.policy import Normalization
    from train.metadata import env_metadata

    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    scenarios, env_config = training_families(config)
    rng = np.random.default_rng(config.seed)
    members = 2 * config.pairs
    own = members // config.workers  # the members this process scores (each worker as many)
    pool = None
    if config.workers > 1:
        from train.es_workers import WorkerPool

        pool = WorkerPool(config, own)
    train_run = Families(scenarios, env_config, own, config.episodes)
    check_run = Families(scenarios, env_config, 1, config.validation_episodes)
    population = MLPPopulation(train_run.observation_size, config.hidden)
    theta = population.initial(rng)

    start = time.perf_counter()
    # observation statistics from the baseline itself (θ₀ acts as the baseline), then fixed
    first = check_run.returns(population, theta[None], (0.0, 1.0), config.validation_seed, True)
    seen = first["observations"]
    mean, var = seen.mean(axis=0), seen.var(axis=0)
    std = np.sqrt(var + 1e-8)  # as agents.policy.Normalization applies it
    normalization = (mean, std)
    if config.anchored:
        names = [f.name for f in train_run.episodes.fields]
        index = np.array([names.index(n) for n in ANCHORED_FIELDS])
        population.anchor = index, np.clip((0.0 - mean[index]) / std[index], -10.0, 10.0)
    per_generation = members * config.episodes * train_run.steps * len(scenarios)
    per_generation *= train_run.episodes.num_followers  # env steps, in follower slots
    history = [{"generation": 0, "timesteps": 0, "seconds": 0.0, **_row(first)}]
    best, best_theta = first["reward"][0], theta.copy()

    adam_m, adam_v = np.zeros_like(theta), np.zeros_like(theta)
    bar = _bar(config)
    generation = 0
    # beside the workers, one kernel thread here (train/kernel_threads.py)
    threads = set_kernel_threads(1) if pool is not None else None
    try:
        for generation in range(1, config.generations + 1):
            noise = rng.standard_normal((config.pairs, population.size))
            thetas = np.concatenate([theta + config.sigma * noise, theta - config.sigma * noise])
            seed = int(rng.integers(2**31 - 1))
            if pool is not None:  # the other processes' members first go out, then ours run
                pool.submit(thetas[own:], normalization, population.anchor, seed, config.paired)
            scores = train_run.returns(population, thetas[:own], normalization, seed,
                                       paired=config.paired)["reward"]  # fmt: skip
            if pool is not None:
                scores = np.concatenate([scores, pool.collect()])
            shaped = centred_ranks(scores)
            gradient = (shaped[: config.pairs] - shaped[config.pairs :]) @ noise
            gradient /= 2 * config.pairs * config.sigma
            gradient -= config.weight_decay * theta
            adam_m = 0.9 * adam_m + 0.1 * gradient
            adam_v = 0.999 * adam_v + 0.001 * gradient**2
            step = (
                adam_m / (1 - 0.9**generation) / (np.sqrt(adam_v / (1 - 0.999**generation)) + 1e-8)
            )
            theta = theta + config.learning_rate * step  # ascent: higher reward
            seconds = time.perf_counter() - start
            over = (
                config.time_limit_minutes is not None and seconds > 60 * config.time_limit_minutes
            )
            last = generation == config.generations or over
            if generation % config.validation_every == 0 or last:
                check = check_run.returns(population, theta[None], normalization,
                                          config.validation_seed)  # fmt: skip
                history.append({"generation": generation, "timesteps": generation * per_generation,
                                "seconds": seconds, **_row(check)})  # fmt: skip
                if check["reward"][0] > best:
                    best, best_theta = check["reward"][0], theta.copy()
                if bar is not None:
                    bar.set_postfix(generation=generation, reward=f"{check['reward'][0]:.4f}",
                                    d_P=f"{check['procrustes'][0]:.3f}")  # fmt: skip
            if bar is not None:
                bar.update(time.perf_counter() - start)
            if over:
                break
    finally:
        if threads is not None:
            set_kernel_threads(threads)
        if bar is not None:
            bar.close()
        if pool is not None:
            pool.close()

    metadata = env_metadata("es", train_run.episodes, _Recorded(config))
    metadata["es"] = {  # the recipe; where it was written is not the model's
        k: v for k, v in dataclasses.asdict(config).items() if k not in ("env", "out")
    }
    metadata["neighbours"] = config.neighbours
    stats = Normalization(mean, var, clip=10.0, epsilon=1e-8)
    for name, kept in (("es_model", best_theta), ("final_model", theta)):
        path = out / f"{name}.npz"
        population.export(kept).save(path)
        stats.save(path.with_suffix("").with_suffix(".normalization.npz"))
        sidecar = {**metadata, "normalize_observations": True}
        path.with_suffix(".policy.json").write_text(json.dumps(sidecar, indent=2))
    spent = {k: sum(r.seconds[k] for r in train_run.runs + check_run.runs)
             for k in ("env", "policy")}  # fmt: skip
    seconds = time.perf_counter() - start
    summary = {
        "generations": generation,
        "seconds": seconds,
        "share_env": spent["env"] / seconds,
        "share_policy": spent["policy"] / seconds,
        "baseline_validation": history[0],
        "kept_validation_reward": float(best),
        "env_steps": generation * per_generation,
    }  # fmt: skip
    (out / "evaluations.json").write_text(json.dumps(history, indent=2))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    from train import report

    baseline = {str(env_config.residual): history[0]["procrustes_mean"]}
    report.learning_curve({out.name or "es": out}, out / "learning_curve.png", baseline)
    return summary


@dataclass
class _Recorded:
    """The fields :func:`train.metadata.env_metadata` reads, from an ESConfig."""

    config: ESConfig

    @property
    def scenario(self) -> str:
        return self.config.scenario

    @property
    def eval_seed(self) -> int:
        return self.config.validation_seed

    @property
    def env(self) -> dict[str, Any]:
        return self.config.env


def _row(result: dict[str, np.ndarray]) -> dict[str, float]:
    """A validation result as evaluations.json keeps it (the keys SB3 runs write too)."""
    return {"procrustes_mean": float(result["procrustes"][0]),
            "broken": float(result["broken"][0]), "reward": float(result["reward"][0])}  # fmt: skip


class _Progress:
    """A bar over the run's bound: its wall-clock limit (seconds) when it has one, else its
    generations."""

    def __init__(self, config: ESConfig) -> None:
        from tqdm.auto import tqdm

        self.limit = config.time_limit_minutes
        if self.limit is not None:
            layout = "{desc}: {percentage:3.0f}%|{bar}| {n}/{total} s [{elapsed}{postfix}]"
            self.bar = tqdm(total=round(60 * self.limit), desc="es", bar_format=layout)
        else:
            self.bar = tqdm(total=config.generations, desc="es", unit="generation")
        self.done = 0

    def update(self, seconds: float) -> None:
        if self.limit is None:
            self.bar.update(1)
            return
        now = min(round(seconds), self.bar.total)
        self.bar.update(now - self.done)
        self.done = now

    def set_postfix(self, **values: str) -> None:
        self.bar.set_postfix(**values)

    def close(self) -> None:
        self.bar.close()


def _bar(config: ESConfig) -> _Progress | None:
    return _Progress(config) if config.progress_bar else None
