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


def _run(name, sensors, seconds=10.0, batch=2, seed=3):
    """|estimate − truth| along an lpsi_io run, from 1 s on (T, B, F, 4: sr1, sr2, sa, μ)."""
    scenario = get_scenario(name)
    steps, start = round(seconds / scenario.sim.control_dt), round(1.0 / scenario.sim.control_dt)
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
        if k >= start:
            rows.append(np.abs(guess - truth))
        actions[:, :1], actions[:, 1:] = leader.act(view), law.act(view)
        sim.step(actions)
        view = formation_view(sim)
    return np.array(rows)


EXACT = est.Sensors(ground_speed_noise=0.0)


@pytest.mark.parametrize("name", ["paper_b_mu03", "paper_b_mu07"])
def test_noise_free_estimates_converge_to_the_truth(name):
    """A constant μ̂ cannot pass both scenarios (0.3 and 0.7 against a prior of 0.5)."""
    errors = _run(name, EXACT)
    assert errors[..., :3].max() < 1e-6  # slip ratios and slip angle, 1-10 s
    assert errors[-2000:, ..., 3].max() < 1e-3  # μ over the last 2 s


def test_dead_reckoning_without_a_ground_speed_sensor_drifts_slowly():
    errors = _run("paper_b_mu03", est.Sensors(ground_speed=False), seconds=5.0)
    assert errors[..., :3].max() < 0.01  # within 5 s (docs/estimation.md: ~0.085 by 10 s)


@pytest.mark.parametrize("name", ["paper_b_mu03", "paper_b_mu07"])
def test_noisy_sensors_estimate_slip_and_mu(name):
    sensors = est.Sensors(encoder_noise=0.05, gyro_noise=0.01, accelerometer_noise=0.1)
    errors = _run(name, sensors, seconds=15.0)
    assert np.median(errors[..., :2]) < 0.005  # slip ratio
    assert np.median(errors[..., 2]) < 0.002  # slip angle, rad
    assert np.median(errors[-5000:, ..., 3]) < 0.05  # μ over the last 5 s


def test_the_noise_is_seeded():
    sensors = est.Sensors(encoder_noise=0.05, accelerometer_noise=0.1, ground_speed_noise=0.05)
    first, second = _run("paper_b_mu07", sensors, 1.5), _run("paper_b_mu07", sensors, 1.5)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize(
    "cls, field, value",
    [(est.Sensors, "gyro_noise", -0.1), (est.Sensors, "ground_speed", 1),
     (est.EstimatorSettings, "memory", -1.0), (est.EstimatorSettings, "mu_prior", 5.0)],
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
