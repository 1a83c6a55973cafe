"""Evaluation tables (markdown) and figures (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path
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


def figures(results: dict[str, Any], out: Path) -> list[Path]:
    """distortion_vs_time.png (one slippery episode, every policy) and metric_vs_mu.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    raw = results["raw"]
    first = next(iter(raw.values()))
    mu = first["mu"]
    slippery = np.flatnonzero(mu <= 0.4)
    episode = int(slippery[0]) if slippery.size else 0
    dt = results["control_dt"]
    written = []

    fig, ax = plt.subplots(figsize=(7, 4))
    for policy, metrics in raw.items():
        series = metrics["procrustes"][:, episode]
        ax.plot(dt * np.arange(1, series.size + 1), series, label=policy)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("Procrustes distance d_P (m)")
    ax.set_title(f"{results['scenario']}, episode {episode} (μ = {mu[episode]:.2f})")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    written.append(out / "distortion_vs_time.png")
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    edges = np.linspace(mu.min(), mu.max() + 1e-9, 7)
    centres = 0.5 * (edges[1:] + edges[:-1])
    for policy, metrics in raw.items():
        (points,) = ax.plot(mu, metrics["procrustes_mean"], ".", alpha=0.35)
        binned = [
            metrics["procrustes_mean"][(mu >= lo) & (mu < hi)].mean()
            if ((mu >= lo) & (mu < hi)).any()
            else np.nan
            for lo, hi in zip(edges[:-1], edges[1:], strict=True)
        ]
        ax.plot(centres, binned, "-o", color=points.get_color(), label=policy)
    ax.set_xlabel("μ (base friction of the episode)")
    ax.set_ylabel("time-averaged d_P (m)")
    ax.set_yscale("log")
    ax.set_title(f"{results['scenario']}: distortion vs friction (dots: episodes)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    written.append(out / "metric_vs_mu.png")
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
    left.set_ylabel("held-out mean d_P (m)")
    right.set_xlabel("timesteps (follower slots)")
    right.set_ylabel("held-out episodes that broke formation (%)")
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
