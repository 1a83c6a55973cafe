"""Figures of the paper-B reproduction (matplotlib, Agg; PNG files)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from formation_env.presets import get as get_scenario

TRIANGLE_EVERY = 2.5
"""Seconds between the formation triangles drawn on the trajectories."""
LINEAR_TOP = 3.0
"""Top of the linear d_P panel (m); a run above it says its maximum in the legend."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_paper_b(results: dict[str, dict[str, Any]], out_dir: Path) -> list[Path]:
    """paper_b_trajectories.png (look-ahead points, the desired V, the formation triangle every
    few seconds) and paper_b_distortion.png (d_P vs time, linear and log)."""
    plt = _pyplot()
    keys = [k for k in ("B1", "B2", "B3", "B4") if k in results]
    files = []
    for name, draw in (
        ("paper_b_trajectories.png", _trajectories),
        ("paper_b_distortion.png", _distortion),
    ):
        fig = draw(plt, results, keys)
        files.append(out_dir / name)
        fig.savefig(files[-1], dpi=110)
        plt.close(fig)
    return files


def _trajectories(plt, results: dict[str, dict[str, Any]], keys: list[str]):
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 4.6), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        r = results[key]
        t = np.asarray(r["t"])
        points = np.asarray(r["positions"])  # (T, R, 2)
        desired = np.asarray(r["desired"])
        path = get_scenario(r["scenario"]).make_path().sample(400, length=70.0)
        ax.plot(path[:, 0], path[:, 1], color="0.8", lw=4, zorder=0, label="path")
        for j, color in enumerate(("k", "tab:blue", "tab:orange")):
            ax.plot(points[:, j, 0], points[:, j, 1], color=color, lw=1.2,
                    label="leader" if j == 0 else f"follower {j}")  # fmt: skip
        for when in np.arange(0.0, t[-1] + 1e-9, TRIANGLE_EVERY):
            i = int(np.argmin(np.abs(t - when)))
            tri = np.vstack([points[i], points[i][:1]])
            ax.plot(tri[:, 0], tri[:, 1], color="tab:green", lw=0.8, alpha=0.8)
            want = np.vstack([desired[i], desired[i][:1]])
            ax.plot(want[:, 0], want[:, 1], color="tab:red", lw=0.6, ls=":", alpha=0.8)
        note = " (numerically diverged)" if r["diverged"] else ""
        ax.set_title(f"{key}: {r['title']}{note}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("y (m)")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle(
        f"Paper B: look-ahead points; actual formation (green) and desired (red dotted) "
        f"every {TRIANGLE_EVERY:g} s",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _distortion(plt, results: dict[str, dict[str, Any]], keys: list[str]):
    """d_P against t, linear (clipped at LINEAR_TOP) and log; one legend below both panels."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), layout="constrained")
    top = min(LINEAR_TOP, max(max(results[k]["procrustes"]) for k in keys) * 1.05)
    for key in keys:
        r = results[key]
        label = f"{key}: {r['title']}"
        peak = max(r["procrustes"])
        if peak > top:
            label += f" (off the linear scale: max {peak:.0f} m)"
        for ax in axes:
            ax.plot(r["t"], r["procrustes"], label=label)
    axes[0].set_ylim(0, top)
    axes[1].set_yscale("log")
    for ax in axes:
        ax.axvline(4.0, color="0.6", ls="--", lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("Procrustes distance d_P (m)")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"shape distortion (linear, clipped at {LINEAR_TOP:g} m)", fontsize=9)
    axes[1].set_title("shape distortion (log); dashed: leader reaches the corner", fontsize=9)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2,
               fontsize=8)  # fmt: skip
    return fig
