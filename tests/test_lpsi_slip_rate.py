"""lpsi_slip's gains matched to the control rate (docs/beyond.md): paper B's own at its 1 kHz,
a slower fast pole where paper B's would leave the sampled loop unstable."""

import numpy as np
import pytest
from scipy.linalg import expm

import baselines
from baselines.lpsi import rate_matched_gains
from baselines.rollout import rollout
from formation_env import get_scenario


def _radius(gains, dt):
    """Spectral radius of e⃛ = −k_p e − k_v ė − k_i ë under a zero-order hold, from the
    matrix exponential of the augmented triple integrator (independent of the library's)."""
    a = np.zeros((4, 4))
    a[0, 1] = a[1, 2] = a[2, 3] = 1.0
    e = expm(a * dt)
    return np.abs(np.linalg.eigvals(e[:3, :3] - e[:3, 3:] @ np.array([gains]))).max()


def test_paper_gains_at_and_above_200_hz():
    for dt in (1e-3, 2e-3, 5e-3):
        assert rate_matched_gains(dt) == pytest.approx((50.0, 200.5, 102.0))


def test_paper_gains_are_unstable_sampled_at_50_hz_and_the_default_is_not():
    assert _radius((50.0, 200.5, 102.0), 0.019) < 1.0 < _radius((50.0, 200.5, 102.0), 0.020)
    for dt in np.geomspace(1e-3, 0.5, 25):
        assert _radius(rate_matched_gains(dt), dt) < 1.0, dt
    for dt in (0.0, 0.6):
        with pytest.raises(ValueError, match="control_dt"):
            rate_matched_gains(dt)
    with pytest.raises(ValueError, match="gains"):
        baselines.make("lpsi_slip", gains=(1.0, 2.0))


def test_the_law_takes_the_gains_of_its_control_step():
    scenario = get_scenario("held_out")
    law = baselines.make("lpsi_slip")
    rollout(scenario, baselines.make("leader_io", scenario=scenario), law, steps=2)
    assert law.gains == pytest.approx(rate_matched_gains(scenario.sim.control_dt))
    given = baselines.make("lpsi_slip", gains=(1.0, 2.0, 3.0))
    rollout(scenario, baselines.make("leader_io", scenario=scenario), given, steps=2)
    assert given.gains == (1.0, 2.0, 3.0)
