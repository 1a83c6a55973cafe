"""Paper B's B1–B4, run through the public API (baselines.make + rollout on the presets)."""

import pytest

from baselines.reproduction import paper_b


@pytest.fixture(scope="module")
def results():
    return {key: paper_b.run_experiment(key, record_every=10) for key in paper_b.EXPERIMENTS}


def test_b1_no_slip_converges_after_the_corner(results):
    m = results["B1"]["metrics"]
    assert 4.0 <= m["corner_peak_time"] <= 7.0  # the corner (~5 s)
    assert m["corner_peak"] > m["at_4s"]
    assert m["max_after_15s"] < 0.05
    assert not results["B1"]["diverged"]


def test_b2_slip_07_is_bounded_but_worse_than_b1(results):
    b1, b2 = results["B1"]["metrics"], results["B2"]["metrics"]
    assert not results["B2"]["diverged"]
    assert b2["peak"] < 5.0
    assert b2["corner_peak"] > b1["corner_peak"]
    assert b2["at_20s"] >= 1.5 * b1["at_20s"]


def test_b3_slip_unaware_laws_break_the_formation_at_mu_03(results):
    m = results["B3"]["metrics"]
    assert m["at_20s"] > 2.0 or m["growth_last_5s"] > 0


def test_b4_slip_sensitive_laws_recover_at_mu_03(results):
    m = results["B4"]["metrics"]
    assert m["decreasing_10_to_20s"]
    assert m["at_20s"] < 0.1
    assert m["at_25s"] < 0.05
    assert not results["B4"]["diverged"]


def test_checks_summarise_the_same_verdicts(results):
    verdicts = paper_b.checks(results)
    assert set(verdicts) == {"B1", "B2", "B3", "B4"}
    assert all(v["passed"] for v in verdicts.values())
