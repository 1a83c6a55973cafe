"""The evaluation figures (train/report.py): short policy labels, per-bin 95% CIs, counts."""

from __future__ import annotations

import numpy as np
import pytest

from train import report

pytest.importorskip("matplotlib")

MODEL = "agents/pretrained/ppo_unicycle.zip"


def _results(episodes: int = 30, seed: int = 0) -> dict:
    """An evaluation's shape (what report.figures reads), with made-up per-episode values."""
    rng = np.random.default_rng(seed)
    mu = rng.uniform(0.25, 0.8, episodes)
    raw = {}
    for k, policy in enumerate(("lpsi_io", MODEL)):
        mean = rng.lognormal(np.log(0.2 + 0.3 * k), 0.5, episodes)
        series = np.tile(mean, (50, 1)).astype(np.float32)
        raw[policy] = {"mu": mu, "procrustes_mean": mean, "procrustes": series}
    return {"scenario": "held_out", "episodes": episodes, "seed": seed, "control_dt": 0.02,
            "raw": raw}  # fmt: skip


def test_policy_labels_shorten_model_paths_only():
    labels = report.policy_labels(
        [
            "lpsi_io",
            MODEL,
            "runs/sac_residual_lpsi_io/best_model.zip",
            "runs/a/checkpoints/model_2000.zip",
        ]
    )
    assert labels["lpsi_io"] == "lpsi_io"
    assert labels[MODEL] == "ppo_unicycle (learned)"
    assert labels["runs/sac_residual_lpsi_io/best_model.zip"] == "sac_residual_lpsi_io (learned)"
    assert labels["runs/a/checkpoints/model_2000.zip"] == "a/model_2000 (learned)"
    exported = report.policy_labels(["agents/pretrained/es_residual.npz", "runs/es/es_model.npz"])
    assert list(exported.values()) == ["es_residual (learned)", "es (learned)"]
    both = report.policy_labels(["runs/b/best_model.zip", "runs/c/best_model.zip"])
    assert sorted(both.values()) == ["b (learned)", "c (learned)"]
    clash = report.policy_labels(["runs/b/best_model.zip", "other/b/best_model.zip"])
    assert len(set(clash.values())) == 2


def test_binned_means_are_student_t_intervals():
    from scipy import stats

    mu = np.array([0.1, 0.2, 0.3, 0.6, 0.7, 0.9])
    values = np.array([1.0, 2.0, 4.0, 3.0, 5.0, 7.0])
    means, halves, counts = report.binned_means(mu, values, np.array([0.0, 0.5, 0.8, 1.0]))
    np.testing.assert_array_equal(counts, [3, 2, 1])
    np.testing.assert_allclose(means, [7 / 3, 4.0, 7.0])
    expected = stats.t.ppf(0.975, 2) * np.std([1, 2, 4], ddof=1) / np.sqrt(3)
    assert halves[0] == pytest.approx(expected, rel=1e-3)
    assert halves[2] == 0.0  # one episode: no interval
    empty = report.binned_means(mu, values, np.array([2.0, 3.0]))
    assert np.isnan(empty[0][0]) and empty[2][0] == 0


def test_metric_vs_mu_has_error_bars_counts_and_short_labels():
    from matplotlib.container import ErrorbarContainer

    results = _results()
    fig = report.metric_vs_mu_figure(results)
    ax = fig.axes[0]
    bars = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    assert len(bars) == 2 and all(c.has_yerr for c in bars)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["lpsi_io", "ppo_unicycle (learned)"]
    assert ax.get_legend() is None  # the legend sits below the axes
    # the upper bar of each bin ends at mean + the Student-t half-width of that bin
    raw = results["raw"]["lpsi_io"]
    edges = np.linspace(raw["mu"].min(), raw["mu"].max() + 1e-9, report.MU_BIN_COUNT + 1)
    means, halves, counts = report.binned_means(raw["mu"], raw["procrustes_mean"], edges)
    segments = bars[0].lines[2][0].get_segments()
    tops = np.array([segment[:, 1].max() for segment in segments])
    np.testing.assert_allclose(tops, (means + halves)[counts > 0], rtol=1e-9)
    top_axis = [child for child in ax.child_axes if child is not ax]
    ticks = [t.get_text() for t in top_axis[0].get_xticklabels()]
    assert ticks == [f"n = {n}" for n in counts] and sum(counts) == results["episodes"]
    assert "95% CI" in ax.get_title() and "Student t" in ax.get_title()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_distortion_vs_time_uses_the_short_labels(tmp_path):
    results = _results()
    fig = report.distortion_vs_time_figure(results)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [
        "lpsi_io",
        "ppo_unicycle (learned)",
    ]
    import matplotlib.pyplot as plt

    plt.close(fig)
    written = report.figures(results, tmp_path)
    assert [p.name for p in written] == ["distortion_vs_time.png", "metric_vs_mu.png"]
    assert all(p.stat().st_size > 1000 for p in written)
