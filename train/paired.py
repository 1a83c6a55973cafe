"""Paired comparison of two policies on the same episodes.

Every policy of ``formation evaluate`` runs the same episodes, so the per-episode differences
d_k = reference_k − policy_k of the time-averaged d_P remove the episodes' own spread (μ,
path, start). Reported per policy against a reference: the mean difference with its 95%
Student-t interval, the share of episodes the policy does better on, and the two-sided
Wilcoxon signed-rank p-value (normal approximation with the tie correction; zero differences
dropped). The signed-rank test asks whether the policy is better on a typical episode; the
paired mean is dominated by the rare broken formation (D = 10 m for the rest of its
episode), which is why both are given.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from train.evaluate import MU_BINS, mean_ci

MIN_BIN = 10
"""μ bins with fewer paired episodes are left out (the normal approximation needs ~10)."""


def wilcoxon_p(differences: np.ndarray) -> float:
    """Two-sided p-value of the Wilcoxon signed-rank test that the differences are centred
    on 0 (normal approximation, average ranks for ties, zeros dropped; 1.0 when all are 0)."""
    d = np.asarray(differences, dtype=float)
    d = d[d != 0.0]
    n = d.size
    if n == 0:
        return 1.0
    magnitude = np.abs(d)
    order = np.argsort(magnitude, kind="stable")
    ranks = np.empty(n)
    ranks[order] = np.arange(1, n + 1, dtype=float)
    _, inverse, counts = np.unique(magnitude, return_inverse=True, return_counts=True)
    sums = np.bincount(inverse, weights=ranks)
    ranks = (sums / counts)[inverse]  # average rank within ties
    positive = ranks[d > 0].sum()
    mean = n * (n + 1) / 4
    variance = n * (n + 1) * (2 * n + 1) / 24 - float(np.sum(counts**3 - counts)) / 48
    if variance <= 0:
        return 1.0
    z = (positive - mean) / math.sqrt(variance)
    return math.erfc(abs(z) / math.sqrt(2))


def compare(reference: np.ndarray, policy: np.ndarray) -> dict[str, float]:
    """``reference`` and ``policy`` (n,) per-episode values of a lower-is-better metric."""
    d = np.asarray(reference, dtype=float) - np.asarray(policy, dtype=float)
    summary = mean_ci(d)
    return {
        "mean_difference": summary["mean"],
        "ci": summary["ci"],
        "better_share": float(np.mean(d > 0)),
        "wilcoxon_p": wilcoxon_p(d),
        "n": int(d.size),
    }


def paired(raw: dict[str, dict[str, np.ndarray]], reference: str,
           metric: str = "procrustes_mean") -> dict[str, Any]:  # fmt: skip
    """Every other policy of ``raw`` (evaluate's per-episode arrays) against ``reference``,
    over all episodes and per μ bin."""
    if reference not in raw:
        raise ValueError(f"reference {reference!r} is not one of the policies {list(raw)}")
    base = raw[reference]
    mu = base["mu"]
    out: dict[str, Any] = {}
    for name, values in raw.items():
        if name == reference:
            continue
        entry = {"all": compare(base[metric], values[metric]), "by_mu": {}}
        for low, high in MU_BINS:
            mask = (mu > low) & (mu <= high)
            if mask.sum() >= MIN_BIN:
                entry["by_mu"][f"{low:g}-{high:g}"] = compare(
                    base[metric][mask], values[metric][mask]
                )
        out[name] = entry
    return out


def markdown(comparison: dict[str, Any], reference: str) -> str:
    """One table: a row per policy and μ range."""
    lines = [
        f"### Paired against `{reference}` (time-averaged d_P, same episodes)",
        "",
        f"Difference = `{reference}` − policy (> 0: the policy is better), mean ± 95% CI; "
        "better on: share of episodes; p: two-sided Wilcoxon signed-rank.",
        "",
        "| policy | μ | difference (m) | better on | p | n |",
        "|---|---|---|---|---|---|",
    ]
    for name, entry in comparison.items():
        rows = [("all", entry["all"])] + [
            (f"({b.replace('-', ', ')}]", v) for b, v in entry["by_mu"].items()
        ]
        for label, v in rows:
            lines.append(
                f"| `{name}` | {label} | {v['mean_difference']:+.3f} ± {v['ci']:.3f} | "
                f"{100 * v['better_share']:.0f}% | {v['wilcoxon_p']:.2g} | {v['n']} |"
            )
    return "\n".join(lines) + "\n"
