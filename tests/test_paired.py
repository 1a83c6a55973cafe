"""The paired comparison of `formation evaluate` (train/paired.py) against scipy's tests."""

import numpy as np
import pytest
from scipy import stats

from train.paired import compare, paired, wilcoxon_p


@pytest.mark.parametrize("shift", [0.0, 0.05, 0.3])
def test_wilcoxon_matches_scipy_normal_approximation(shift):
    rng = np.random.default_rng(int(shift * 100))
    d = rng.normal(shift, 1.0, 80)
    d[:6] = np.round(d[:6], 1)  # some ties
    d[6:9] = d[:3]
    expected = stats.wilcoxon(d, zero_method="wilcox", correction=False, method="approx").pvalue
    assert wilcoxon_p(d) == pytest.approx(expected, rel=1e-9)


def test_zeros_are_dropped_and_all_zero_is_no_evidence():
    d = np.array([0.0, 0.0, 1.0, 2.0, -0.5, 3.0, 0.7, 1.1])
    expected = stats.wilcoxon(d, zero_method="wilcox", correction=False, method="approx").pvalue
    assert wilcoxon_p(d) == pytest.approx(expected, rel=1e-9)
    assert wilcoxon_p(np.zeros(5)) == 1.0


def test_one_outlier_dominates_the_mean_not_the_signed_rank():
    rng = np.random.default_rng(0)
    reference = rng.uniform(0.08, 0.12, 80)
    policy = reference - 0.01  # better on every episode by 1 cm ...
    policy[0] = 9.0  # ... but broke once
    result = compare(reference, policy)
    assert result["mean_difference"] < 0 and result["better_share"] == pytest.approx(79 / 80)
    assert result["wilcoxon_p"] < 1e-10
    assert result["mean_difference"] == pytest.approx(np.mean(reference - policy))


def test_paired_bins_by_the_reference_mu_and_skips_small_bins():
    mu = np.repeat([0.3, 0.5, 0.7], [10, 9, 10])
    raw = {
        "a": {"procrustes_mean": np.ones(29), "mu": mu},
        "b": {"procrustes_mean": np.repeat([0.5, 1.0, 2.0], [10, 9, 10]), "mu": mu},
    }
    out = paired(raw, "a")
    assert list(out) == ["b"]
    assert out["b"]["by_mu"]["0-0.4"]["mean_difference"] == pytest.approx(0.5)
    assert out["b"]["by_mu"]["0.6-inf"]["mean_difference"] == pytest.approx(-1.0)
    assert "0.4-0.6" not in out["b"]["by_mu"]  # 9 < MIN_BIN episodes
    with pytest.raises(ValueError, match="reference 'c'"):
        paired(raw, "c")
