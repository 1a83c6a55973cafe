"""Nothing bad reaches the learner: a bad scenario fails at load with one message naming the
file, the field, the value and what is expected; whatever scenario loads, random and bang-bang
actions never give a learner a non-finite observation or reward."""

import dataclasses
import math
import re

import numpy as np
import pytest
import yaml

from formation_env import Scenario, get_scenario, make_vec_env, parallel_env
from formation_env.field_types import ScenarioError

BASE = get_scenario("paper_b_mu07").to_dict()


def _follower(index, **changes):
    def change(data):
        data["follower_start"][index].update(changes)

    return change


def _top(**changes):
    return lambda data: data.update(changes)


BAD_FIELDS = [
    (_follower(0, x=math.nan), "follower_start[0].x", "finite number"),
    (_follower(1, heading=math.inf), "follower_start[1].heading", "finite number"),
    (_follower(0, x=1e300), "follower_start[0].x", "divergence_position"),
    (_top(leader_start=[math.nan, 0.0, 0.0]), "leader_start[0]", "finite number"),
    (_top(leader_start=[0.0, 0.0]), "leader_start", "list of 3"),
    (_top(parents="a"), "parents", "list of integers"),
    (_top(parents=[0, 0.5]), "parents[1]", "integer"),
    (_top(leader_speed="2"), "leader_speed", "finite number"),
    (_top(episode_length="25"), "episode_length", "finite number"),
    (_top(friction=0.5), "friction", "mapping of Friction fields"),
    (_top(sim="fast"), "sim", "mapping of SimParams fields"),
    (_top(plant=3), "plant", "string"),
    (_top(collision_radius=True), "collision_radius", "finite number or None"),
    (_top(path={"name": "l_shape", "corner": -3}), "path", "valid path spec"),
    (lambda d: d["robot"].update(mass="17"), "robot.mass", "finite number"),
    (lambda d: d["robot"].update(mas=3), "robot.mas", "unknown field"),
    (lambda d: d["sim"].update(divergence_position=math.inf), "sim.divergence_position", "finite"),
    (
        lambda d: d["friction"].update(patches=[{"center": [1, "a"], "size": [1.0]}]),
        "friction.patches[0].center[1]",
        "finite number",
    ),
]


def _load(tmp_path, data, suffix=".yaml"):
    path = tmp_path / f"scenario{suffix}"
    path.write_text(yaml.safe_dump(data) if suffix == ".yaml" else __import__("json").dumps(data))
    return path, Scenario.load(path)


@pytest.mark.parametrize("change, field, expected", BAD_FIELDS)
def test_a_bad_field_names_the_file_field_value_and_expectation(tmp_path, change, field, expected):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    change(data)
    with pytest.raises(ScenarioError) as caught:
        _load(tmp_path, data)
    message = str(caught.value)
    assert str(tmp_path / "scenario.yaml") in message
    assert f"Scenario('paper_b_mu07').{field} = " in message
    assert expected in message
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, TypeError)


@pytest.mark.parametrize(
    "text, expected",
    [("", "scenario = None is not a mapping"), ("- 1\n- 2\n", "scenario = [1, 2] is not a mapping"),
     ("a: [1", "valid YAML")],
)  # fmt: skip
def test_a_file_that_is_not_a_mapping_of_fields_is_one_clear_error(tmp_path, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=rf"bad\.yaml: .*{re.escape(expected)}"):
        Scenario.load(path)
    path = tmp_path / "bad.json"
    path.write_text("{")
    with pytest.raises(ScenarioError, match="valid JSON"):
        Scenario.load(path)


def test_python_construction_checks_types_too():
    scenario = get_scenario("paper_b_mu07")
    with pytest.raises(ScenarioError, match=r"leader_speed = '2' is not a finite number"):
        scenario.replace(leader_speed="2")
    with pytest.raises(ScenarioError, match=r"follower_start\[0\]\.psi = nan"):
        scenario.replace(follower_start=({"l": 1.0, "psi": math.nan}, {"x": 0.0, "y": 1.0}))
    with pytest.raises(ScenarioError, match="exactly one of"):
        scenario.replace(follower_start=({"x": 1.0, "y": 2.0, "l": 3.0}, {"x": 0.0, "y": 1.0}))
    # numbers in every spelling a script produces are accepted and stored canonically
    ok = scenario.replace(leader_speed=np.float32(2.0), parents=[np.int64(0), 0])
    assert ok.leader_speed == 2.0 and type(ok.leader_speed) is float and ok.parents == (0, 0)
    assert Scenario.from_dict(ok.to_dict()) == ok


# --- whatever loads, the learner sees finite numbers --------------------------------------
POISON = [math.nan, math.inf, -math.inf, 1e300, -1e300, "2", None, [], {}, [1.0, 2.0], True,
          -1.0, 0.0, 1e-9, 1e9, 7]  # fmt: skip


def _leaves(data, prefix=()):
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _leaves(value, (*prefix, key))
    elif isinstance(data, list) and data and not all(isinstance(v, str) for v in data):
        for i, value in enumerate(data):
            yield from _leaves(value, (*prefix, i))
    yield prefix


def _set(data, where, value):
    for key in where[:-1]:
        data = data[key]
    data[where[-1]] = value


def _assert_finite_run(scenario, rng, steps):
    env = parallel_env(scenario)
    observations, _ = env.reset(seed=int(rng.integers(1 << 30)))
    for _ in range(steps):
        assert all(np.isfinite(o).all() for o in observations.values())
        if not env.agents:
            break
        bang = rng.random() < 0.5
        actions = {
            a: np.sign(rng.uniform(-1, 1, 2)) if bang else rng.uniform(-1, 1, 2) for a in env.agents
        }
        observations, rewards, _, _, _ = env.step(actions)
        assert all(math.isfinite(r) for r in rewards.values()), rewards


def test_random_bad_scenarios_fail_at_load_or_run_finite():
    """Random single-field corruptions of every preset: each is either refused with a
    ScenarioError, or (when it is still a valid scenario) runs with finite observations and
    rewards under random and bang-bang actions."""
    rng = np.random.default_rng(7)
    refused = accepted = 0
    presets = ["paper_b_mu07", "paper_b_no_slip", "paper_a_case1", "held_out"]
    for trial in range(240):
        data = get_scenario(presets[trial % len(presets)]).to_dict()
        data["episode_length"] = 1.0  # short runs; some corruptions change it again
        leaves = [w for w in _leaves(data) if w and w[0] != "name"]
        where = leaves[rng.integers(len(leaves))]
        _set(data, where, POISON[rng.integers(len(POISON))])
        try:
            scenario = Scenario.from_dict(data)
        except ScenarioError:
            refused += 1
            continue
        accepted += 1
        _assert_finite_run(scenario.replace(episode_length=min(scenario.episode_length, 1.0)),
                           rng, steps=50)  # fmt: skip
    print(f"refused {refused}, accepted {accepted}")
    assert refused > 100 and accepted > 20, (refused, accepted)


# --- the fuzz: random and bang-bang actions over every plant, mu in [0.05, 1.2] -----------
CONFIGS = [("kinematic", "unicycle"), ("rigid", "torque"), ("rigid", "unicycle"),
           ("slip", "torque"), ("slip", "unicycle")]  # fmt: skip


def _fuzz(follower_steps_per_config: int, seed: int) -> int:
    base = get_scenario("random")
    randomization = dataclasses.replace(base.randomization, mu_range=(0.05, 1.2))
    rng = np.random.default_rng(seed)
    total = 0
    for plant, action_type in CONFIGS:
        leader = "kanayama" if plant == "kinematic" else "leader_io"
        scenario = base.replace(plant=plant, randomization=randomization, episode_length=6.0,
                                leader_policy=leader)  # fmt: skip
        venv = make_vec_env(scenario, num_formations=64, seed=seed, action_type=action_type)
        observations = venv.reset()
        steps = 0
        while steps < follower_steps_per_config:
            actions = rng.uniform(-1.0, 1.0, (venv.num_envs, 2))
            bang = rng.random(venv.num_envs) < 0.5
            actions[bang] = np.sign(actions[bang]) * rng.uniform(1.0, 3.0, (bang.sum(), 1))
            observations, rewards, dones, infos = venv.step(actions)
            assert np.isfinite(observations).all() and np.isfinite(rewards).all()
            for info in (infos[i] for i in np.flatnonzero(dones)):
                assert np.isfinite(info["terminal_observation"]).all()
            steps += venv.num_envs
        venv.close()
        total += steps
    return total


def test_fuzz_1e5_follower_steps_are_all_finite():
    assert _fuzz(20_480, seed=3) >= 100_000


@pytest.mark.slow
def test_fuzz_1e6_follower_steps_are_all_finite():
    assert _fuzz(204_800, seed=11) >= 1_000_000


def test_arrays_integral_floats_and_huge_integers():
    scenario = get_scenario("paper_b_mu07")
    arrays = scenario.replace(desired_distance=np.full(2, 4.0), leader_start=np.zeros(3),
                              parents=np.array([0, 0]), leader_speed=np.array(2.0))  # fmt: skip
    assert arrays.desired_distance == (4.0, 4.0) and arrays.parents == (0, 0)
    assert type(arrays.leader_speed) is float and arrays.leader_start == (0.0, 0.0, 0.0)
    assert scenario.replace(parents=(0.0, 0.0)).parents == (0, 0)
    with pytest.raises(ScenarioError, match=r"leader_speed = 1000+ is not a finite number"):
        scenario.replace(leader_speed=10**400)
