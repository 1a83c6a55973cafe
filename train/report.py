"""Evaluation tables (markdown) and figures (matplotlib, Agg)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path, PurePath
from typing import Any

import numpy as np

COLUMNS = (
    ("procrustes_mean", "mean d_P (m)", 3),
    ("procrustes_final", "final d_P (m)", 3),
    ("rms_distance_error", "RMS e_l (m)", 3),
    ("rms_bearing_error", "RMS e_ψ (rad)", 3),
    ("effort", "effort ‖u‖²", 3),
    ("reward", "reward/step", 2),
)


def _cell(entry: dict[str, float], digits: int) -> str:
    return f"{entry['mean']:.{digits}f} ± {entry['ci']:.{digits}f}"


def _broken(entry: dict[str, float]) -> str:
    return f"{100 * entry['mean']:.0f}% [{100 * entry['low']:.0f}, {100 * entry['high']:.0f}]"


def table(summaries: dict[str, dict[str, Any]]) -> str:
    """One markdown table: a row per policy, mean ± 95% CI per metric, broken share."""
    header = ["policy", *(title for _, title, _ in COLUMNS), "broke formation", "n"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for policy, entries in summaries.items():
        cells = [_cell(entries[key], digits) for key, _, digits in COLUMNS]
        cells += [_broken(entries["broken"]), str(entries["broken"]["n"])]
        lines.append("| " + " | ".join([f"`{policy}`", *cells]) + " |")
    return "\n".join(lines)


def markdown(results: dict[str, Any]) -> str:
    """The evaluation report: all episodes, then one table per μ bin."""
    summary = results["summary"]
    parts = [
        f"## {results['scenario']}: {results['episodes']} episodes (seed {results['seed']})",
        "",
        "Mean ± 95% CI over episodes (Student t); broken share with its Wilson interval.",
        "",
        table({p: s["all"] for p, s in summary.items()}),
    ]
    bins = sorted({b for s in summary.values() for b in s["by_mu"]})
    for name in bins:
        parts += ["", f"### μ in ({name.replace('-', ', ')}]", ""]
        parts.append(table({p: s["by_mu"][name] for p, s in summary.items() if name in s["by_mu"]}))
    return "\n".join(parts) + "\n"


GENERIC_STEMS = ("best_model", "final_model", "model", "es_model")
"""Model file names that say nothing: their folder (the run) names the policy instead."""
MU_BIN_COUNT = 6
"""Equal-width μ bins of metric_vs_mu.png."""


def _is_model_path(name: str) -> bool:
    return name.endswith((".zip", ".npz")) or "/" in name or "\\" in name


def _model_label(name: str, with_folder: bool = False) -> str:
    path = PurePath(name.replace("\\", "/"))
    stem = path.stem if path.suffix in (".zip", ".npz") else path.name
    folder = path.parent
    if folder.name == "checkpoints":  # RUN/checkpoints/model_<timesteps>.zip
        folder, with_folder = folder.parent, True
    if folder.name and with_folder:
        stem = f"{folder.name}/{stem}"
    elif folder.name and stem in GENERIC_STEMS:
        stem = folder.name
    return f"{stem} (learned)"


def policy_labels(policies: Iterable[str]) -> dict[str, str]:
    """Short legend labels: a saved model's path → its file stem + " (learned)" (the run folder
    when the file is ``best_model.zip`` or the like); baseline names unchanged. Labels that
    would collide fall back to folder/stem, then to the name itself."""
    names = list(policies)
    labels = {n: _model_label(n) if _is_model_path(n) else n for n in names}
    for fallback in (lambda n: _model_label(n, with_folder=True), lambda n: n):
        clashes = {n for n in names if list(labels.values()).count(labels[n]) > 1}
        for name in clashes:
            labels[name] = fallback(name) if _is_model_path(name) else name
    return labels


def binned_means(
    mu: np.ndarray, values: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per μ bin [edges[k], edges[k+1]): (mean, 95% CI half-width (Student t over the bin's
    episodes; 0 for one episode), episode count); NaN mean and CI for an empty bin."""
    from train.evaluate import mean_ci  # lazily: `formation plot` needs no simulator

    means, halves, counts = [], [], []
    for low, high in zip(edges[:-1], edges[1:], strict=True):
        inside = values[(mu >= low) & (mu < high)]
        entry = mean_ci(inside) if inside.size else {"mean": np.nan, "ci": np.nan, "n": 0}
        means.append(entry["mean"])
        halves.append(entry["ci"])
        counts.append(entry["n"])
    return np.asarray(means), np.asarray(halves), np.asarray(counts, dtype=int)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def distortion_vs_time_figure(results: dict[str, Any]):
    """distortion_vs_time.png's figure: d_P against t in the first slippery (μ ≤ 0.4) episode,
    one line per policy."""
    plt = _pyplot()
    raw = results["raw"]
    labels = policy_labels(raw)
    mu = next(iter(raw.values()))["mu"]
    slippery = np.flatnonzero(mu <= 0.4)
    episode = int(slippery[0]) if slippery.size else 0
    fig, ax = plt.subplots(figsize=(7.5, 4.6), layout="constrained")
    for policy, metrics in raw.items():
        series = metrics["procrustes"][:, episode]
        t = results["control_dt"] * np.arange(1, series.size + 1)
        ax.plot(t, series, label=labels[policy])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("Procrustes distance d_P (m)")
    ax.set_title(f"{results['scenario']}, episode {episode} (μ = {mu[episode]:.2f})")
    ax.grid(alpha=0.3)
    fig.legend(loc="outside lower center", ncols=3, fontsize=9)
    return fig


def _bin_counts(ax, centres: np.ndarray, counts: np.ndarray, edges: np.ndarray) -> None:
    """The episode count of each μ bin on a top axis (off the data); light lines at the bin
    edges."""
    top = ax.secondary_xaxis("top")
    top.set_xticks(centres, labels=[f"n = {count}" for count in counts])
    top.tick_params(length=0, labelsize=8, labelcolor="0.3")
    for edge in edges:
        ax.axvline(edge, color="0.85", lw=0.8, zorder=0)


def metric_vs_mu_figure(results: dict[str, Any]):
    """metric_vs_mu.png's figure: each episode's time-averaged d_P against its μ (dots) and,
    per μ bin, the mean with its 95% Student-t interval (error bars, dodged per policy; the
    episode count of each bin on the top axis)."""
    plt = _pyplot()
    raw = results["raw"]
    labels = policy_labels(raw)
    mu = next(iter(raw.values()))["mu"]
    edges = np.linspace(mu.min(), mu.max() + 1e-9, MU_BIN_COUNT + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    values = {p: np.asarray(m["procrustes_mean"], dtype=float) for p, m in raw.items()}
    positive = np.concatenate([v[v > 0] for v in values.values()])
    floor = 0.5 * float(positive.min()) if positive.size else 1e-3
    fig, ax = plt.subplots(figsize=(8.0, 5.2), layout="constrained")
    width = 0.5 * (edges[1] - edges[0])
    for k, (policy, series) in enumerate(values.items()):
        (dots,) = ax.plot(mu, series, ".", ms=4, alpha=0.25)
        means, halves, counts = binned_means(mu, series, edges)
        shift = (k - (len(values) - 1) / 2) * width / max(len(values), 1)
        low = np.minimum(halves, means - floor)  # a log axis: cut at the floor
        ax.errorbar(centres + shift, means, yerr=[low, halves], fmt="-o", ms=4, capsize=3,
                    color=dots.get_color(), label=labels[policy])  # fmt: skip
    _bin_counts(ax, centres, counts, edges)  # every policy ran the same episodes
    ax.set_yscale("log")
    ax.set_ylim(bottom=floor)
    ax.set_xlabel("μ (base friction of the episode)")
    ax.set_ylabel("time-averaged d_P per episode (m)")
    ax.set_title(
        f"{results['scenario']}: distortion vs friction, {results['episodes']} episodes\n"
        "dots: episodes; bars: bin mean ± 95% CI (Student t over the bin's n episodes, "
        "cut at the axis)",
        fontsize=10,
    )
    ax.grid(alpha=0.3, which="both", axis="y")
    fig.legend(loc="outside lower center", ncols=3, fontsize=9)
    return fig


def figures(results: dict[str, Any], out: Path) -> list[Path]:
    """distortion_vs_time.png (one slippery episode, every policy) and metric_vs_mu.png
    (d_P against μ, binned means with 95% CIs) in ``out`` (created if missing)."""
    plt = _pyplot()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, build in (
        ("distortion_vs_time.png", distortion_vs_time_figure),
        ("metric_vs_mu.png", metric_vs_mu_figure),
    ):
        fig = build(results)
        written.append(out / name)
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    return written


def to_json(results: dict[str, Any]) -> dict[str, Any]:
    """results without the time series; per-episode metrics as lists."""
    episodes = {
        policy: {k: np.asarray(v).tolist() for k, v in metrics.items() if k != "procrustes"}
        for policy, metrics in results["raw"].items()
    }
    return {**{k: v for k, v in results.items() if k != "raw"}, "per_episode": episodes}


def learning_curve(runs: dict[str, Path], out: Path, baselines: dict[str, float] | None = None):
    """learning_curve.png: held-out mean d_P (left) and broken share (right) vs timesteps for
    each run folder (its evaluations.json); ``baselines`` draws horizontal reference lines."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for label, folder in runs.items():
        history = json.loads((Path(folder) / "evaluations.json").read_text())
        steps = [h["timesteps"] for h in history]
        left.plot(steps, [h["procrustes_mean"] for h in history], "-o", ms=3, label=label)
        right.plot(steps, [100 * h["broken"] for h in history], "-o", ms=3, label=label)
    for name, value in (baselines or {}).items():
        left.axhline(value, ls="--", lw=1, color="grey", label=f"{name} ({value:.3g} m)")
    left.set_xlabel("timesteps (follower slots)")
    left.set_ylabel("evaluation mean d_P (m)")
    right.set_xlabel("timesteps (follower slots)")
    right.set_ylabel("evaluation episodes that broke formation (%)")
    left.set_yscale("log")
    for ax in (left, right):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
