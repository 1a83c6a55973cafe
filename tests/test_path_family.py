"""The leader path family: per-formation paths drawn at reset (domain randomisation as data)."""

import math

import numpy as np
import pytest

import baselines
from baselines.rollout import rollout
from formation_env import paths, presets
from formation_env.scenario import Randomization
from formation_env.sim import BatchSim


def test_l_shape_turn_angle_generalises_paper_b_l():
    assert paths.make({"name": "l_shape", "turn_angle": math.pi / 2}) == paths.make("l_shape")
    angle = 0.7
    path = paths.make({"name": "l_shape", "corner": 10.0, "turn_angle": angle})
    far = np.array([10.0, 0.0]) + 20.0 * np.array([math.cos(angle), math.sin(angle)])
    q = path.query(far[None], segment=np.array([1]))
    assert q.heading[0] == pytest.approx(angle)
    assert q.lateral[0] == pytest.approx(0.0, abs=1e-12)
    assert q.arc_length[0] == pytest.approx(30.0)
    with pytest.raises(ValueError, match="turn_angle"):
        paths.make({"name": "l_shape", "turn_angle": 3.0})


def test_pool_query_equals_each_paths_own_query():
    specs = presets.TRAINING_PATHS[:2] + presets.TRAINING_PATHS[-2:]
    pool = paths.PathPool(specs)
    rng = np.random.default_rng(0)
    points = rng.uniform(-5, 25, (40, 2))
    index = rng.integers(0, len(specs), 40)
    q = pool.query(points, index=index)
    for b in range(40):
        own = paths.make(specs[index[b]]).query(points[b : b + 1])
        assert q.lateral[b] == own.lateral[0]
        assert q.heading[b] == own.heading[0]


def test_bad_path_family_names_the_field():
    with pytest.raises(ValueError, match="unknown path name"):
        Randomization(paths=({"name": "zigzag"},))
    with pytest.raises(ValueError, match="Randomization.paths"):
        Randomization(paths=())


def test_training_and_held_out_families_are_disjoint():
    train = {repr(sorted(p.items())) for p in presets.get("random").path_specs}
    test = {repr(sorted(p.items())) for p in presets.get("held_out").path_specs}
    assert len(train) == len(presets.TRAINING_PATHS) and not train & test


def test_each_leader_follows_its_own_drawn_path():
    scenario = presets.get("random").replace(episode_length=8.0)
    sim = BatchSim(scenario, batch_size=16, seed=3)
    drawn = sim.path_index.copy()
    assert len(set(drawn.tolist())) > 3  # formations got different paths
    assert (BatchSim(scenario, batch_size=16, seed=3).path_index == drawn).all()
    leader = baselines.make("leader_io", scenario=scenario)
    trajectory = rollout(scenario, leader, baselines.make("lpsi_io"), batch_size=16, seed=3)
    end = trajectory.look_ahead[-1, :, 0]
    pool = scenario.make_path_pool()
    own = np.abs(pool.query(end, index=drawn).lateral)
    assert own.max() < 1.0 and np.median(own) < 0.05  # each leader is on ITS path
    first = np.abs(pool.query(end, index=np.zeros(16, dtype=int)).lateral)
    assert first.max() > 2.0  # ... which is not the first path of the family for all


def test_compiled_frame_equals_the_numpy_queries():
    from formation_env.paths.frame import CompiledFrame

    specs = presets.TRAINING_PATHS + presets.HELD_OUT_PATHS[:3]
    pool = paths.PathPool(specs)
    frame = CompiledFrame(pool.paths)
    rng = np.random.default_rng(1)
    n = 4000
    index = rng.integers(0, len(specs), n)
    # points near each path: a sampled path point (or beyond its ends) plus up to 2 m off
    points = np.empty((n, 2))
    for b in range(n):
        sample = pool.paths[index[b]].sample(60, length=60.0)
        points[b] = sample[rng.integers(0, 60)] + rng.uniform(-2.0, 2.0, 2)
    segment = pool.query(points, index=index).segment
    segment = np.maximum(segment - rng.integers(0, 2, n), 0)  # some must switch
    got = frame.frame(points, segment, index)
    moved = pool.advance(points, segment, index)
    q = pool.query(points, moved, index)
    np.testing.assert_array_equal(got[0], moved)
    np.testing.assert_allclose(got[1], q.lateral, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (got[2] - q.heading))), 0.0, atol=1e-9)
    np.testing.assert_allclose(got[3], q.curvature, atol=1e-7)


def test_equal_specs_share_one_built_path_and_its_search_index(monkeypatch):
    from formation_env.paths import registry

    spec = dict(presets.HELD_OUT_PATHS[0])
    first, again = paths.make(spec), paths.make(dict(spec))
    assert first is again  # two pools of one family build each path's index once
    assert paths.PathPool([spec]).paths[0] is first
    other = paths.make({**spec, "seed": spec["seed"] + 5000})
    assert other is not first and other != first
    # a spec json cannot spell is built afresh each time, never shared
    odd = {"name": "circle", "radius": np.float32(4.0)}
    assert paths.make(odd) is not paths.make(odd)
    # bad specs are not remembered: they raise every time
    for _ in range(2):
        with pytest.raises(ValueError, match="turn_angle"):
            paths.make({"name": "l_shape", "turn_angle": 3.0})
    # least recently used out first, the bound held
    monkeypatch.setattr(registry, "BUILT_PATHS", 2)
    registry._built.clear()
    a, b = paths.make("circle"), paths.make("straight")
    assert paths.make("circle") is a  # now the most recent
    paths.make("figure_eight")  # evicts "straight"
    assert len(registry._built) == 2
    assert paths.make("circle") is a and paths.make("straight") is not b
