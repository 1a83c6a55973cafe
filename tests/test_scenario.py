"""Parameters and scenarios: validation messages, presets, YAML/JSON round trips."""

import dataclasses
import math

import pytest

from formation_env import (
    FollowerStart,
    Friction,
    FrictionPatch,
    InnerLoopParams,
    Randomization,
    RobotParams,
    Scenario,
    SimParams,
    TractionParams,
    available_scenarios,
    get_scenario,
)

INVALID = [
    (RobotParams, "mass", -1.0),
    (RobotParams, "inertia", 0.0),
    (RobotParams, "wheel_inertia", math.nan),
    (RobotParams, "wheel_radius", 10.0),
    (RobotParams, "half_axle", -0.1),
    (RobotParams, "com_offset", -0.01),
    (RobotParams, "look_ahead", 0.0),
    (RobotParams, "torque_max", math.inf),
    (RobotParams, "speed_max", 0.0),
    (RobotParams, "turn_rate_max", -4.0),
    (TractionParams, "stiffness", 0.0),
    (TractionParams, "shape", 2.5),
    (TractionParams, "curvature", 1.5),
    (TractionParams, "velocity_epsilon", 0.0),
    (InnerLoopParams, "proportional_gain", -1.0),
    (InnerLoopParams, "integral_gain", -2.0),
    (SimParams, "physics_dt", 0.0),
    (SimParams, "control_dt", -1.0),
    (SimParams, "divergence_position", 0.0),
    (SimParams, "divergence_speed", -1.0),
]


@pytest.mark.parametrize("cls, field, value", INVALID)
def test_invalid_parameter_names_field_value_and_range(cls, field, value):
    with pytest.raises(
        ValueError, match=rf"{cls.__name__}\.{field} = .*(allowed range|not a finite number)"
    ):
        cls(**{field: value})


def test_sim_params_need_a_whole_number_of_substeps_and_a_known_integrator():
    with pytest.raises(ValueError, match="whole multiple"):
        SimParams(physics_dt=1e-3, control_dt=2.5e-3)
    with pytest.raises(ValueError, match="integrator"):
        SimParams(integrator="rk45")
    assert SimParams(physics_dt=1e-3, control_dt=0.02).substeps == 20


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"plant": "hovercraft"}, "plant"),
        ({"parents": (0, 2)}, "parents"),
        ({"desired_distance": (5.0,)}, "desired_distance"),
        ({"desired_bearing": (4.0, 0.0)}, "desired_bearing"),
        ({"leader_speed": 500.0}, "leader_speed"),
        ({"episode_length": 0.0}, "episode_length"),
        ({"collision_radius": -1.0}, "collision_radius"),
        ({"path": {"corner": 3.0}}, "path"),
    ],
)
def test_invalid_scenario_fields_raise_naming_the_field(changes, field):
    with pytest.raises(ValueError, match=field):
        get_scenario("paper_b_mu07").replace(**changes)


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ValueError, match="valid fields"):
        get_scenario("paper_b_mu07").replace(mu=0.3)
    with pytest.raises(ValueError, match="valid presets"):
        get_scenario("paper_z")
    with pytest.raises(ValueError, match="unknown field"):
        Scenario.from_dict({"name": "x", "robots": 3})
    with pytest.raises(ValueError, match="exactly one of"):
        FollowerStart(x=1.0, y=2.0, l=3.0, psi=0.1)
    with pytest.raises(ValueError, match="FrictionPatch.size"):
        FrictionPatch(shape="rectangle", size=(1.0,))
    with pytest.raises(ValueError, match="mu_range"):
        Randomization(mu_range=(0.8, 0.2))


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
@pytest.mark.parametrize("name", sorted(available_scenarios()))
def test_presets_round_trip_through_files(name, suffix, tmp_path):
    scenario = get_scenario(name)
    if name == "paper_b_mu07":  # exercise the nested data too
        patch = FrictionPatch(shape="disc", center=(5.0, 1.0), size=(2.0,), mu=0.2)
        scenario = scenario.replace(friction=Friction(mu=0.7, patches=(patch,)))
    path = tmp_path / f"s{suffix}"
    scenario.save(path)
    loaded = Scenario.load(path)
    assert loaded == scenario
    assert get_scenario(str(path)) == scenario


def test_presets_match_spec_section_6():
    b = get_scenario("paper_b_mu03")
    assert (b.plant, b.friction.mu, b.sim.control_dt, b.episode_length) == ("slip", 0.3, 1e-3, 25)
    assert b.desired_bearing == (3 * math.pi / 4, -3 * math.pi / 4)
    assert b.formation_broken_distance is None
    a = get_scenario("paper_a_case2")
    assert a.plant == "kinematic" and a.episode_length == 90 and a.collision_radius is None
    assert [(s.l, s.psi) for s in a.follower_start] == [(1.5, 0.7)] * 3
    assert dataclasses.replace(a).max_steps == 90_000
