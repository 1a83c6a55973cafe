"""Sensor noise and action delay as scenario data: every policy meets them, the truth is scored.

- the scenario fields validate and round-trip (a named level is accepted);
- the view the policies read is noisy where the sensors are (and consistent: the l-ψ errors
  follow the noisy poses), the rewards and d_P read the truth, the noise is seeded;
- the delay holds back every follower's commands: learners and scripted baselines;
- every follower baseline runs under the named noise levels on every plant it claims;
- the slip-sensitive law's broadcast filter is what keeps it working under noise.
"""

import numpy as np
import pytest

import baselines
from baselines.base import Policy
from baselines.rollout import rollout
from formation_env import get_scenario
from formation_env.episode import EnvConfig, FormationEpisodes
from formation_env.field_types import ScenarioError
from formation_env.observe import follower_observations, formation_view
from formation_env.scenario import Scenario
from formation_env.sensor_noise import NOISE_LEVELS, SensorNoise
from train.evaluate import run_episodes

FOLLOWERS = (
    "lpsi_kinematic", "lpsi_io", "lpsi_slip", "lpsi_slip_estimated", "lpsi_slip_robust", "itvsmc",
    "smc",
)  # fmt: skip


def test_fields_validate_and_round_trip(tmp_path):
    scenario = get_scenario("paper_b_mu07").replace(sensor_noise="low", actuation_delay=2)
    assert scenario.sensor_noise == NOISE_LEVELS["low"] and scenario.sensor_noise.active
    path = tmp_path / "s.yaml"
    scenario.save(path)
    assert Scenario.load(path) == scenario
    with pytest.raises(ScenarioError, match=r"sensor_noise = 'loud'.*'low'"):
        scenario.replace(sensor_noise="loud")
    with pytest.raises(ScenarioError, match=r"SensorNoise.gyro = -0.1 .*\[0, 1000\)"):
        SensorNoise(gyro=-0.1)
    with pytest.raises(ScenarioError, match=r"actuation_delay = 1001 .*\[0, 1000\]"):
        scenario.replace(actuation_delay=1001)
    assert not get_scenario("paper_b_mu07").sensor_noise.active


def _episodes(level, seed=3, **config):
    scenario = get_scenario("held_out").replace(sensor_noise=level)
    run = FormationEpisodes(scenario, 8, EnvConfig(**config))
    observation = run.reset(simulator_seed=seed)
    return run, observation


def test_policies_read_the_noisy_view_and_the_truth_is_scored():
    run, observation = _episodes("high")
    truth = formation_view(run.sim)
    noisy = run.view
    error = noisy.position - truth.position
    assert 0.02 < error.std() < 0.08  # the localisation noise, 0.05 m per axis
    # the l-ψ errors follow the noisy poses: recomputed by the same measurement of them
    assert not np.allclose(noisy.distance, truth.distance)
    assert np.abs(noisy.distance - truth.distance).max() < 0.5
    # the learners' observation is built from the view the baselines read
    expected = follower_observations(noisy)
    np.testing.assert_allclose(observation, expected.astype(np.float32), rtol=1e-6, atol=1e-6)
    result = run.step(np.zeros((8, 2, 2)))
    np.testing.assert_array_equal(result.info["procrustes"], run.sim.shape_distortion())
    assert not np.allclose(run.view.position, formation_view(run.sim).position)


def test_the_noise_is_seeded_and_absent_without_it():
    first, _ = _episodes("low", seed=5)
    again, _ = _episodes("low", seed=5)
    other, _ = _episodes("low", seed=6)
    np.testing.assert_array_equal(first.view.motion, again.view.motion)
    quiet, _ = _episodes("none", seed=5)
    assert not np.array_equal(first.view.motion, quiet.view.motion)
    assert not np.array_equal(first.view.position, other.view.position)
    np.testing.assert_array_equal(quiet.view.motion, formation_view(quiet.sim).motion)
    metrics = [
        run_episodes(
            baselines.make("lpsi_io"),
            get_scenario("held_out").replace(sensor_noise="low", episode_length=2.0),
            4,
            11,
        )["procrustes_mean"]
        for _ in range(2)
    ]
    np.testing.assert_array_equal(*metrics)


class _Counter(Policy):
    """A follower law whose command is its own call count: the delay is read off the plant."""

    name = "counter"
    action_type = "unicycle"

    def reset(self, view, mask=None):
        self.calls = 0

    def act(self, view):
        self.calls += 1
        return np.full((view.batch_size, view.num_followers, 2), 0.01 * self.calls)


def test_the_delay_holds_back_every_followers_commands():
    scenario = get_scenario("paper_a_case1").replace(actuation_delay=3, episode_length=0.2)
    run = rollout(scenario, baselines.make("kanayama", scenario=scenario), _Counter(), seed=0)
    applied = run.actions[1:, 0, 1:, 0]  # (T, F) the followers' commands as applied
    expected = 0.01 * np.maximum(np.arange(1, applied.shape[0] + 1) - 3, 1)
    np.testing.assert_allclose(applied, np.repeat(expected[:, None], applied.shape[1], 1))
    # learners through the env: the scenario's delay adds to the env option's
    episodes = FormationEpisodes(scenario.replace(actuation_delay=1), 1, EnvConfig(action_delay=1))
    episodes.reset(seed=0)
    seen = []
    for k in range(1, 6):
        episodes.step(np.full((1, scenario.num_followers, 2), 0.1 * k))
        seen.append(episodes.sim.last_action[0, 1, 0] / scenario.robot.speed_max)
    np.testing.assert_allclose(seen, [0.1, 0.1, 0.1, 0.2, 0.3])


def _claims(name, plant):
    return plant in baselines.make(name).plants


@pytest.mark.parametrize("level", ["low", "high"])
@pytest.mark.parametrize(
    "plant, follower",
    [(p, f) for p in ("kinematic", "rigid", "slip") for f in FOLLOWERS if _claims(f, p)],
)
def test_every_follower_baseline_runs_under_noise(plant, follower, level):
    scenario = get_scenario("random").replace(plant=plant, sensor_noise=level, episode_length=10.0)
    leader = "kanayama" if plant == "kinematic" else scenario.leader_policy
    run = rollout(scenario, baselines.make(leader, scenario=scenario), baselines.make(follower),
                  batch_size=4, seed=11, record_every=25)  # fmt: skip
    for name in ("position", "procrustes", "actions", "distance", "bearing"):
        assert np.isfinite(getattr(run, name)).all(), name
    assert not run.diverged.any()


def test_the_broadcast_filter_keeps_the_slip_sensitive_law_working_under_noise():
    scenario = get_scenario("held_out").replace(sensor_noise="low")
    filtered = run_episodes(baselines.make("lpsi_slip"), scenario, 16, 20000)
    raw = run_episodes(baselines.make("lpsi_slip", jerk_filter=0.0), scenario, 16, 20000)
    exact = run_episodes(baselines.make("lpsi_slip"), get_scenario("held_out"), 16, 20000)
    assert filtered["procrustes_mean"].mean() < 0.5 * raw["procrustes_mean"].mean()
    assert filtered["broken"].sum() < raw["broken"].sum()
    # without noise the default differences the raw broadcast, as paper B does
    unfiltered = run_episodes(baselines.make("lpsi_slip", jerk_filter=0.0),
                              get_scenario("held_out"), 16, 20000)  # fmt: skip
    np.testing.assert_array_equal(exact["procrustes_mean"], unfiltered["procrustes_mean"])


def test_a_stateful_residual_baseline_acts_once_per_view_after_a_partial_reset():
    scenario = get_scenario("held_out")
    run = FormationEpisodes(scenario, 2, EnvConfig(residual="lpsi_slip_robust"))
    run.reset(simulator_seed=1)
    for _ in range(5):
        run.step(np.zeros((2, 2, 2)))
    integral = run.residual._sliding[1].copy()
    run.reset(mask=np.array([True, False]))
    np.testing.assert_array_equal(run.residual._sliding[1], integral)  # not advanced again
    # the reset formation is advanced once, as a law started on this view is
    started = baselines.make("lpsi_slip_robust")
    started.reset(run.view)
    started.act(run.view)
    np.testing.assert_array_equal(run.residual._sliding[0], started._sliding[0])
    assert run.residual._sliding[0, :, 4].all()  # its surface started


def _driven(mask_at, **options):
    """Formation 0's follower observations over 20 steps of a law reading the noisy view,
    formation 1 reset at step ``mask_at`` (None: never)."""
    scenario = get_scenario("held_out").replace(sensor_noise="low")
    run = FormationEpisodes(scenario, 2, EnvConfig(**options))
    run.reset(seed=3)
    law, seen = baselines.make("lpsi_io"), []
    law.reset(run.view)
    for k in range(20):
        if k == mask_at:
            run.reset(mask=np.array([False, True]))
            law.reset(run.view, np.array([False, True]))
        result = run.step(np.clip(law.act(run.view) / run.action_scale, -1, 1))
        seen.append(result.observations[0])
    return np.array(seen)


@pytest.mark.parametrize("options", [{}, {"estimated_mu": True}], ids=["view", "estimated_mu"])
def test_a_partial_reset_does_not_shift_the_other_formations_noise(options):
    np.testing.assert_array_equal(_driven(10, **options), _driven(None, **options))


def test_compiled_hooks_are_refused_with_sensor_noise():
    from formation_env import hook_examples

    noisy = get_scenario("held_out").replace(sensor_noise="low")
    with pytest.raises(ValueError, match="compiled hooks .* sensor noise"):
        FormationEpisodes(noisy, 1, EnvConfig(**hook_examples.COMPILED))


@pytest.mark.parametrize(
    "changes, options",
    [({}, {}), ({"sensor_noise": "low"}, {}), ({"actuation_delay": 1}, {}),
     ({}, {"estimated_mu": True})],
    ids=["exact", "noise", "delay", "estimated_mu"],
)  # fmt: skip
def test_the_fused_route_runs_only_without_noise_delay_or_estimator(changes, options):
    run = FormationEpisodes(get_scenario("held_out").replace(**changes), 2, EnvConfig(**options))
    run.reset(seed=0)
    assert (run._laws is not None) == (not changes and not options)
