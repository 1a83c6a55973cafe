"""The online slip and friction estimator (formation_env.estimation) against the simulator's
true slip ratios, slip angle and μ; and the slip-sensitive law fed by it."""

import numpy as np
import pytest

import baselines
from formation_env import BatchSim, get_scenario
from formation_env import estimation as est
from formation_env.dynamics.quantities import slip_angle, slip_ratios
from formation_env.field_types import ScenarioError
from formation_env.observe import formation_view


def _run(name, sensors, steps=500, batch=2, seed=3):
    """Estimates and truths along an lpsi_io run (after 1 s)."""
    scenario = get_scenario(name)
    sim = BatchSim(scenario, batch_size=batch, seed=seed)
    leader, law = baselines.make("leader_io", scenario=scenario), baselines.make("lpsi_io")
    view = formation_view(sim)
    estimator = est.SlipEstimator(sensors, seed=seed)
    leader.reset(view), law.reset(view), estimator.reset(view)
    rows = []
    actions = np.zeros((batch, sim.num_robots, 2))
    for k in range(steps):
        e = estimator.update(view)[:, 1:]
        state = sim.state[:, 1:]
        truth = np.concatenate(
            [slip_ratios(state, scenario.robot, scenario.traction),
             slip_angle(state, scenario.robot, scenario.traction)[..., None],
             view.mu[:, 1:, None]], axis=-1,
        )  # fmt: skip
        guess = e[..., [est.SLIP_RIGHT, est.SLIP_LEFT, est.SLIP_ANGLE, est.MU]]
        if k >= 50:
            rows.append(np.abs(guess - truth))
        actions[:, :1], actions[:, 1:] = leader.act(view), law.act(view)
        sim.step(actions)
        view = formation_view(sim)
    return np.array(rows)  # (T, B, F, 4): |error| of sr1, sr2, sa, μ


EXACT = est.Sensors(ground_speed_noise=0.0)


@pytest.mark.parametrize("name", ["paper_b_mu03", "paper_b_mu07"])
def test_noise_free_estimates_converge_to_the_truth(name):
    """A constant μ̂ cannot pass both scenarios (0.3 and 0.7 against a prior of 0.5)."""
    errors = _run(name, EXACT)
    assert errors[..., :3].max() < 1e-6  # slip ratios and slip angle
    assert errors[-100:, ..., 3].max() < 1e-3  # μ over the last 2 s


def test_dead_reckoning_without_a_ground_speed_sensor_stays_close():
    errors = _run("paper_b_mu03", est.Sensors(ground_speed=False))
    assert errors[..., :3].max() < 0.01
    assert np.median(errors[..., 3]) < 0.05


def test_noisy_sensors_on_slippery_ground():
    """Slip is estimated to the encoder's resolution; μ̂ under noise is NOT accurate at these
    manoeuvres (docs/estimation.md says so): only its bounds are asserted."""
    sensors = est.Sensors(encoder_noise=0.05, gyro_noise=0.01, accelerometer_noise=0.1)
    errors = _run("paper_b_mu03", sensors, steps=600)
    assert np.median(errors[..., :2]) < 0.005  # slip ratio
    assert np.median(errors[..., 2]) < 0.002  # slip angle, rad
    settings = est.EstimatorSettings()
    assert (errors[..., 3] <= max(settings.mu_max - 0.3, 0.3 - settings.mu_min)).all()


def test_the_noise_is_seeded():
    sensors = est.Sensors(encoder_noise=0.05, accelerometer_noise=0.1, ground_speed_noise=0.05)
    first, second = _run("paper_b_mu07", sensors, 80), _run("paper_b_mu07", sensors, 80)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize(
    "cls, field, value",
    [(est.Sensors, "gyro_noise", -0.1), (est.Sensors, "ground_speed", 1),
     (est.EstimatorSettings, "forgetting", 1.5), (est.EstimatorSettings, "mu_prior", 5.0)],
)  # fmt: skip
def test_bad_settings_name_the_field(cls, field, value):
    with pytest.raises(ScenarioError, match=field):
        cls(**{field: value})


def test_estimated_law_reads_the_estimate_not_the_truth():
    """With exact sensors the estimated law drives as lpsi_slip; told a wrong prior and no
    excitation (standing start of B4 at 1 s), its μ differs and so do its torques."""
    scenario = get_scenario("paper_b_mu07")
    sim = BatchSim(scenario, batch_size=1, seed=0)
    view = formation_view(sim)
    true_law = baselines.make("lpsi_slip")
    estimated = baselines.make("lpsi_slip_estimated", sensors={"ground_speed_noise": 0.0},
                               settings={"mu_prior": 0.2, "excitation": 1e3})  # fmt: skip
    true_law.reset(view), estimated.reset(view)
    a, b = true_law.act(view), estimated.act(view)
    assert estimated.estimator.estimates[0, 1:, est.MU] == pytest.approx(0.2)
    assert np.abs(a - b).max() > 1e-3
    motion = est.estimated_motion(view, estimated.estimator.estimates)
    np.testing.assert_array_equal(motion[:, 0], view.motion[:, 0])  # the leader's broadcast
