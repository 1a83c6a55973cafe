"""The observation spec is the one source: the compiled vector, the spaces and the docstrings
all follow it."""

import inspect
import itertools

import numpy as np
import pytest

from formation_env import observation_spec as spec
from formation_env.geometry import wrap_angle
from formation_env.observe import follower_observations, formation_view
from formation_env.pettingzoo_env import FormationParallelEnv
from formation_env.presets import get
from formation_env.sim import BatchSim
from formation_env.single import FollowerEnv


def test_pettingzoo_docstring_table_is_the_spec():
    doc = inspect.cleandoc(FormationParallelEnv.__doc__)
    assert spec.markdown_table() in doc


def test_gymnasium_docstring_counts_are_the_spec():
    sizes = {option: len(spec.block(option)) for option in (None, *spec.OPTIONS)}
    doc = " ".join(FollowerEnv.__doc__.split())
    assert f"({sizes[None]} entries, +{sizes['slip_signals']} with ``slip_signals``" in doc
    assert f"+{sizes['true_mu']} with ``true_mu``" in doc
    assert f"+{sizes['residual']} with ``residual``" in doc


def test_names_are_unique_and_blocks_ordered():
    names = [f.name for f in spec.FIELDS]
    assert len(set(names)) == len(names)
    options = [f.option for f in spec.FIELDS]
    order = [None, *spec.OPTIONS]
    assert options == sorted(options, key=order.index)  # blocks are contiguous, in order
    with pytest.raises(KeyError, match="no observation entry"):
        spec.position("frobnicate")
    with pytest.raises(ValueError, match="not one of"):
        spec.block("frobnicate")


@pytest.mark.parametrize("slip, mu", list(itertools.product([False, True], repeat=2)))
def test_compiled_entries_by_name(slip, mu):
    """Each compiled entry, found by its NAME in the spec, equals an independent computation
    from the view's fields."""
    sim = BatchSim(get("random"), batch_size=4, seed=2)
    sim.step(np.random.default_rng(0).uniform(-5, 5, (4, sim.num_robots, 2)))
    view = formation_view(sim)
    obs = follower_observations(view, slip, mu)
    names = spec.names(slip, mu)
    assert obs.shape == (4, sim.num_robots - 1, len(names))
    at = {name: obs[..., i] for i, name in enumerate(names)}
    parent = view.parents[1:]
    heading = view.heading[:, 1:]
    expected = {
        "distance_error": view.distance - view.desired_distance,
        "bearing_error": wrap_angle(view.bearing - view.desired_bearing),
        "sin_relative_heading": np.sin(view.relative_heading),
        "forward_speed": view.forward_speed[:, 1:],
        "turn_rate": view.turn_rate[:, 1:],
        "wheel_speed_left": view.wheel_speeds[:, 1:, 1],
        "leader_speed": view.forward_speed[:, parent],
        "leader_turn_acceleration": view.turn_acceleration[:, parent],
        "leader_acceleration_y": -np.sin(heading) * view.look_ahead_acceleration[:, parent, 0]
        + np.cos(heading) * view.look_ahead_acceleration[:, parent, 1],
        "distance": view.distance,
        "cos_bearing": np.cos(view.bearing),
    }
    if mu:
        expected["true_mu"] = view.mu[:, 1:]
    if slip:
        v0 = view.forward_speed[:, 1:]
        ground = v0 - sim.scenario.robot.half_axle * view.turn_rate[:, 1:]
        rolling = sim.scenario.robot.wheel_radius * view.wheel_speeds[:, 1:, 1]
        eps = sim.scenario.traction.velocity_epsilon
        expected["slip_ratio_left"] = (rolling - ground) / np.maximum(np.abs(ground), eps)
    for name, value in expected.items():
        np.testing.assert_allclose(at[name], value, rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.mark.parametrize(
    "options", [{}, {"slip_signals": True}, {"true_mu": True}, {"residual": "lpsi_io"}]
)
def test_every_face_sizes_its_space_from_the_spec(options):
    from formation_env import make_vec_env, parallel_env

    flags = {
        "slip_signals": options.get("slip_signals", False),
        "true_mu": options.get("true_mu", False),
        "residual": "residual" in options,
    }
    n = len(spec.fields(**flags))
    par = parallel_env("paper_b_mu07", **options)
    assert par.observation_space("follower_0").shape == (n,)
    assert par.reset(seed=0)[0]["follower_0"].shape == (n,)
    assert FollowerEnv("paper_b_mu07", **options).observation_space.shape == (n,)
    venv = make_vec_env("paper_b_mu07", num_formations=2, **options)
    assert venv.observation_space.shape == (n,)


def test_every_env_option_is_documented_on_both_faces():
    from dataclasses import fields

    from formation_env.episode import EnvConfig

    for face in (FormationParallelEnv, FollowerEnv):
        arguments = face.__doc__.split("## Arguments")[1].split("## Version History")[0]
        missing = [f.name for f in fields(EnvConfig) if f"``{f.name}``" not in arguments]
        assert not missing, (face.__name__, missing)


def test_unknown_options_raise_type_error_as_python_does():
    from formation_env import parallel_env

    with pytest.raises(TypeError, match="frameskip"):
        parallel_env("paper_b_mu07", frameskip=4)
    with pytest.raises(TypeError, match="frameskip"):
        FollowerEnv("paper_b_mu07", frameskip=4)
