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


EVERY_KIND = (
    {"name": "circle", "radius": 4.0},
    {"name": "circle", "radius": 6.0, "center_x": 2.0, "counterclockwise": False},
    {"name": "straight", "heading": 0.3, "x0": -1.0},
    {"name": "sinusoid"},  # paper A's
    {"name": "figure_eight", "size": 3.0},  # tight: curvature up to 1.6 /m
)
FAMILIES = {
    "training and held out": presets.TRAINING_PATHS + presets.HELD_OUT_PATHS[:3],
    "out of family": presets.OUT_OF_FAMILY_PATHS,
    "every kind": EVERY_KIND + presets.HELD_OUT_PATHS[14:18],
}


def _points_near(pool, index, rng, spread):
    """A sampled point of each formation's path (beyond an open path's ends too) plus up to
    ``spread`` m off in x and y."""
    points = np.empty((index.size, 2))
    samples = [path.sample(80, length=80.0) for path in pool.paths]
    for b, k in enumerate(index):
        points[b] = samples[k][rng.integers(0, 80)] + rng.uniform(-spread, spread, 2)
    return points


@pytest.mark.parametrize("family", FAMILIES)
def test_compiled_frame_equals_the_numpy_queries(family):
    from formation_env.paths.frame import CompiledFrame

    specs = FAMILIES[family]
    pool = paths.PathPool(specs)
    frame = CompiledFrame(pool.paths)
    rng = np.random.default_rng(1)
    n = 3000
    index = rng.integers(0, len(specs), n)
    points = _points_near(pool, index, rng, 2.0)
    points[: n // 10] = _points_near(pool, index[: n // 10], rng, 12.0)  # far off, far inside
    crossing = [k for k, p in enumerate(pool.paths) if p.name == "figure_eight"]
    if crossing:  # the eight's crossing: two stretches of the curve almost equally near
        index[-50:] = crossing[0]
        points[-50:] = rng.uniform(-0.05, 0.05, (50, 2))
    points[0] = np.nan  # a non-finite point: NaN results, as the numpy query's
    segment = pool.query(np.nan_to_num(points), index=index).segment
    segment = np.maximum(segment - rng.integers(0, 2, n), 0)  # some must switch
    got = frame.frame(points, segment, index)
    moved = pool.advance(points, segment, index)
    q = pool.query(points, moved, index)
    np.testing.assert_array_equal(got[0], moved)
    np.testing.assert_allclose(got[1], q.lateral, rtol=0, atol=1e-12)
    turn = np.angle(np.exp(1j * (got[2][1:] - q.heading[1:])))
    np.testing.assert_allclose(turn, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[3], q.curvature, rtol=1e-12, atol=1e-12)
    assert np.isnan(got[1][0]) and np.isnan(q.lateral[0])


@pytest.mark.parametrize("family", FAMILIES)
def test_compiled_reference_equals_each_paths_reference(family):
    specs = FAMILIES[family]
    pool = paths.PathPool(specs)
    rng = np.random.default_rng(2)
    n = 3000
    index = rng.integers(0, len(specs), n)
    # before the start (open curves' start rays), along, beyond the ends and round the loops
    times = rng.uniform(-20.0, 200.0, n)
    times[:10] = 0.0
    got = pool.reference_array(times, index)
    expected = pool.reference(times, index)
    for column, name in enumerate(("x", "y", "heading", "speed", "turn_rate")):
        want = getattr(expected, name)
        if name == "heading":
            difference = np.angle(np.exp(1j * (got[:, column] - want)))
            np.testing.assert_allclose(difference, 0.0, rtol=0, atol=1e-12)
        else:
            np.testing.assert_allclose(got[:, column], want, rtol=1e-12, atol=1e-12)


def test_a_path_class_of_ones_own_takes_the_numpy_queries():
    class Drifting(paths.CirclePath):  # a user's subclass: its queries may differ
        pass

    pool = paths.PathPool([Drifting(radius=3.0)])
    assert pool.compiled_frame() is None
    points = np.array([[4.0, 0.5], [0.0, -2.0]])
    segment, lateral, heading, curvature = pool.frame(points, np.zeros(2, dtype=np.int64))
    q = paths.CirclePath(radius=3.0).query(points)
    np.testing.assert_array_equal(lateral, q.lateral)
    reference = pool.reference_array(np.array([0.5, 7.0]))
    expected = paths.CirclePath(radius=3.0).reference([0.5, 7.0])
    np.testing.assert_allclose(reference[:, 0], expected.x)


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


def test_a_pool_of_one_path_answers_every_formation_whatever_its_index():
    pool = paths.PathPool([{"name": "circle", "radius": 4.0}])
    points = np.array([[5.0, 0.5], [5.0, 0.5]])
    index = np.array([0, 7])  # a family's index: the one path answers for every formation
    lateral = pool.frame(points, np.zeros(2, dtype=np.int64), index)[1]
    np.testing.assert_array_equal(lateral, pool.query(points, index=index).lateral)
    reference = pool.reference_array(np.array([1.0, 1.0]), index)
    np.testing.assert_array_equal(reference[0], reference[1])


def test_the_compiled_queries_name_a_bad_path_or_segment_index():
    pool = paths.PathPool([{"name": "l_shape"}, {"name": "straight"}])
    points = np.zeros((1, 2))
    with pytest.raises(ValueError, match=r"path index 2\.\.2 outside .* \[0, 1\]"):
        pool.frame(points, np.zeros(1, dtype=np.int64), np.array([2]))
    with pytest.raises(ValueError, match="path index"):
        pool.reference_array(np.zeros(1), np.array([-1]))
    with pytest.raises(ValueError, match="segment index"):  # the straight line has one
        pool.frame(points, np.ones(1, dtype=np.int64), np.array([1]))
    segment = pool.frame(points, np.ones(1, dtype=np.int64), np.array([0]))[0]
    assert segment.tolist() == [1]  # the L's second segment is one


def test_a_polyline_reference_at_a_nan_time_is_the_numpy_one():
    pool = paths.PathPool([{"name": "l_shape"}])
    got = pool.reference_array(np.array([np.nan]))
    want = pool.reference(np.array([np.nan]))
    assert np.isnan(got[0, 0]) and np.isnan(want.x[0])
    assert got[0, 2] == want.heading[0]


def test_a_path_index_of_another_length_than_the_points_is_refused():
    pool = paths.PathPool([{"name": "l_shape"}, {"name": "circle"}])
    points, segment = np.zeros((6, 2)), np.zeros(6, dtype=np.int64)
    short = np.array([1, 1])
    with pytest.raises(ValueError, match=r"path index of shape \(2,\) for 6 formations"):
        pool.frame(points, segment, short)
    with pytest.raises(ValueError, match="path index of shape"):
        pool.reference_array(np.zeros(6), short)
    with pytest.raises(ValueError, match="path index of shape"):
        pool.query(points, index=short)  # the numpy queries too
    with pytest.raises(ValueError, match="segment"):
        pool.compiled_frame().frame(points, segment[:2], np.zeros(6, dtype=np.int64))


def test_a_curve_too_long_to_scan_keeps_the_numpy_queries():
    from formation_env.paths.frame import MAX_SCAN_SAMPLES, CompiledFrame

    long = paths.make({"name": "figure_eight", "size": 600.0})  # ~3.7 km
    assert long._sample_u.size > MAX_SCAN_SAMPLES
    pool = paths.PathPool([long, {"name": "circle"}])
    assert pool.compiled_frame() is None
    with pytest.raises(ValueError, match="figure_eight|FigureEight"):
        CompiledFrame(pool.paths)
    points, index = np.array([[1.0, 0.5], [5.0, 0.1]]), np.array([0, 1])
    lateral = pool.frame(points, np.zeros(2, dtype=np.int64), index)[1]
    np.testing.assert_array_equal(lateral, pool.query(points, index=index).lateral)
