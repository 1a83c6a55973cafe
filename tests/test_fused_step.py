"""The fused control step (baselines/fused_step.py: the learners' commands, the physics, the
outcome and the scripted laws of the next step in one compiled call) against the plain route
(the policies' act in Python, BatchSim.step, the post-step call): bitwise the same episodes."""

import warnings

import numpy as np
import pytest

from formation_env import get_scenario
from formation_env.episode import EnvConfig, FormationEpisodes


def _episodes(fused, name, batch, learners, changes, config, teammates="lpsi_io"):
    scenario = get_scenario(name).replace(**changes)
    episodes = FormationEpisodes(scenario, batch, EnvConfig(**config), learners=learners,
                                 teammates=teammates if learners else None)  # fmt: skip
    if not fused:  # the plain route, as without compiled scripted laws
        object.__setattr__(episodes, "_fusable", False)
    return episodes


def _run(fused, name, batch, learners=None, changes=None, config=None, steps=160,
         teammates="lpsi_io", jerk_filter=None, policy=None):  # fmt: skip
    """The step results of a run with random actions and partial resets (``policy``: a
    teammates' Policy object in place of the named one)."""
    episodes = _episodes(fused, name, batch, learners, changes or {}, config or {}, teammates)
    if policy is not None:
        object.__setattr__(episodes, "teammates", policy)
    if jerk_filter is not None:
        episodes.teammates.jerk_filter = jerk_filter
    episodes.reset(seed=3)
    assert (episodes._laws is not None) == fused
    rng = np.random.default_rng(0)
    results = []
    for i in range(steps):
        actions = rng.uniform(-1.3, 1.3, (batch, episodes.num_followers, 2))  # some clipped
        result = episodes.step(actions)
        info = result.info
        results.append((result.observations, result.rewards, result.terminated, result.truncated,
                        info["procrustes"], info["distance_error"], info["reward_terms"].array,
                        info["termination"], info["time"], episodes.sim.state.copy(),
                        getattr(episodes.leader, "segment", np.zeros(0)).copy()))  # fmt: skip
        done = result.terminated | result.truncated
        if i % 37 == 20:
            done[::2] = True  # a partial reset
        if done.any():
            episodes.reset(mask=None if batch == 1 else done)
    return results


CASES = [
    ("paper_b_mu07", 1, None, {}, {}),  # parallel_env: leader_io, every follower learns
    ("paper_b_mu07", 1, [1], {}, {}),  # Follower-v0: an lpsi_io teammate
    ("paper_b_mu03", 3, [0], {"leader_policy": "leader_slip"}, {}),
    ("paper_b_mu07", 2, None, {"episode_length": 0.1}, {"observation_noise": 0.1}),
    ("random", 40, None, {}, {}),  # spline paths, the threaded kernel, partial resets
    # every path kind: figure eights, sinusoids, sharper splines and L corners
    ("out_of_family", 24, [0], {"leader_policy": "leader_slip"}, {}),
    ("paper_b_mu07", 2, None, {"path": {"name": "circle", "radius": 6.0}}, {}),
    # kanayama on the compiled reference of other paths than its sinusoid
    ("paper_a_case1", 2, None, {"path": {"name": "figure_eight", "size": 6.0}}, {}),
    ("paper_a_case2", 1, None, {"path": {"name": "circle", "radius": 6.0}}, {}),
    ("out_of_family", 16, None, {"plant": "kinematic", "leader_policy": "kanayama"}, {}),
]


@pytest.mark.parametrize("name, batch, learners, changes, config", CASES)
def test_the_fused_step_equals_the_plain_step(name, batch, learners, changes, config):
    fused = _run(True, name, batch, learners, changes, config)
    plain = _run(False, name, batch, learners, changes, config)
    for step, (a, b) in enumerate(zip(fused, plain, strict=True)):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {step}")
    if "episode_length" in changes:
        assert any(r[3].any() for r in plain)  # truncation and its reset were exercised


SLIP_TEAMMATES = [
    ("paper_b_mu03", 3, [0], {"leader_policy": "leader_slip"}, None),
    ("paper_b_mu07", 1, [1], {}, 0.3),  # the low-pass on the broadcast: filtered state
    ("random", 40, [0], {}, 0.2),  # the threaded kernel, partial resets keep the others' state
]


@pytest.mark.parametrize("name, batch, learners, changes, jerk_filter", SLIP_TEAMMATES)
def test_slip_sensitive_teammates_fused_equal_their_plain_act(name, batch, learners, changes,
                                                              jerk_filter):  # fmt: skip
    runs = [_run(fused, name, batch, learners, changes, teammates="lpsi_slip",
                 jerk_filter=jerk_filter) for fused in (True, False)]  # fmt: skip
    for step, (a, b) in enumerate(zip(*runs, strict=True)):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {step}")


KINEMATIC = [
    ("paper_a_case1", 1, None),  # parallel_env: kanayama, every follower learns
    ("paper_a_case2", 3, [1]),  # Follower-v0: lpsi_kinematic teammates, partial resets
    ("paper_a_case1", 40, [0, 2]),  # the threaded kernel
]


@pytest.mark.parametrize("name, batch, learners", KINEMATIC)
def test_the_kinematic_plant_fused_equals_its_plain_step(name, batch, learners):
    runs = [_run(fused, name, batch, learners, teammates="lpsi_kinematic")
            for fused in (True, False)]  # fmt: skip
    for step, (a, b) in enumerate(zip(*runs, strict=True)):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {step}")


SLIDING_MODE = [
    ("paper_a_case1", 1, [1], "smc"),  # Follower-v0: two smc teammates
    ("paper_a_case2", 3, [0], "smc"),  # partial resets keep the others' integrals
    ("paper_a_case1", 40, [2], "itvsmc_bounds"),  # the threaded kernel
    ("paper_b_mu07", 3, [0], "smc"),  # unicycle commands through the wheel-speed loop
    ("paper_a_case1", 1, [0], "itvsmc"),  # tightened at the leader's first broadcast
    ("paper_a_case2", 5, [1], "itvsmc"),  # ... after partial resets too
    ("random", 40, [0], "itvsmc"),  # varied starts: some designs tightened, some not
]


@pytest.mark.parametrize("name, batch, learners, teammates", SLIDING_MODE)
def test_sliding_mode_teammates_fused_equal_their_plain_act(name, batch, learners, teammates):
    import baselines

    runs = []
    for fused in (True, False):
        policy = None
        if teammates == "itvsmc_bounds":  # no tightening at the first broadcast
            policy = baselines.make("itvsmc", initial_leader="bounds")
        elif teammates == "itvsmc":
            policy = baselines.make("itvsmc")
        with warnings.catch_warnings():  # itvsmc's designs that cannot fit, on both routes
            warnings.simplefilter("ignore")
            runs.append(_run(fused, name, batch, learners, teammates="smc", policy=policy))
        if policy is not None:
            assert np.isfinite(policy.parameters()["C1"]).all()
            if teammates == "itvsmc":  # every first broadcast was seen and acted on
                assert not policy._pending.any()
    for step, (a, b) in enumerate(zip(*runs, strict=True)):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {step}")


def test_the_fused_itvsmc_tightens_its_design_as_its_act_does():
    runs = []
    for fused in (True, False):
        episodes = _episodes(fused, "random", 24, [0], {}, {}, "itvsmc")
        episodes.reset(seed=5)
        assert (episodes._laws is not None) == fused
        before = episodes.teammates.parameters()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(3):
                episodes.step(np.zeros((24, episodes.num_followers, 2)))
        runs.append((before, episodes.teammates.parameters(), episodes.sim.state.copy()))
    (before, fused_after, fused_state), (_, plain_after, plain_state) = runs
    lowered = fused_after["C1"] < before["C1"]
    assert lowered.any()  # some designs were tightened at the first broadcast
    for name in fused_after:
        np.testing.assert_array_equal(fused_after[name], plain_after[name])
    np.testing.assert_array_equal(fused_state, plain_state)


@pytest.mark.parametrize(
    "name, teammates", [("paper_b_mu07", "lpsi_io"), ("paper_a_case1", "itvsmc")]
)
def test_a_read_only_reset_mask_is_taken(name, teammates):
    runs = []
    for fused in (True, False):
        episodes = _episodes(fused, name, 3, [0], {}, {}, teammates)
        episodes.reset(seed=0)
        zeros = np.zeros((3, episodes.num_followers, 2))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(2):
                episodes.step(zeros)
            episodes.reset(mask=np.broadcast_to(np.array([True, False, True]), (3,)))
            results = [episodes.step(zeros).observations for _ in range(3)]
        runs.append((results, episodes.sim.state.copy()))
    (fused_obs, fused_state), (plain_obs, plain_state) = runs
    np.testing.assert_array_equal(fused_state, plain_state)
    for a, b in zip(fused_obs, plain_obs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_kanayama_on_the_fused_route_keeps_its_last_error_and_command():
    episodes = _episodes(True, "paper_a_case1", 2, None, {}, {})
    episodes.reset(seed=0)
    assert episodes._laws is not None
    episodes.step(np.zeros((2, episodes.num_followers, 2)))
    leader = episodes.leader
    error, command = leader.last_error.copy(), leader.last_command.copy()
    plain = type(leader)(scenario=episodes.scenario)
    plain.act(episodes.view)  # the law on the same measurement: the next step's command
    np.testing.assert_array_equal(error, plain.last_error)
    np.testing.assert_array_equal(command, plain.last_command)


@pytest.mark.parametrize("name, batch, learners", [("paper_b_mu03", 3, [0]), ("random", 40, [0])])
def test_the_robust_slip_law_fused_equals_its_plain_act(name, batch, learners):
    import baselines

    runs = []
    for fused in (True, False):
        policy = baselines.make("lpsi_slip_robust", switching_gain=(5.0, 3.0))
        runs.append(_run(fused, name, batch, learners, {"leader_policy": "leader_slip"},
                         teammates="lpsi_slip", policy=policy))  # fmt: skip
    for step, (a, b) in enumerate(zip(*runs, strict=True)):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {step}")
    # the outer loop acted: the robots went elsewhere than under lpsi_slip alone
    plain_law = _run(True, name, batch, learners, {"leader_policy": "leader_slip"},
                     teammates="lpsi_slip")  # fmt: skip
    assert not np.array_equal(plain_law[-1][9], runs[0][-1][9])


@pytest.mark.parametrize("teammates", ["smc", "itvsmc"])
def test_sliding_mode_internals_on_the_fused_route_are_those_of_act(teammates):
    import copy

    import baselines

    policy = baselines.make(teammates, initial_leader="bounds") if teammates == "itvsmc" else None
    episodes = _episodes(True, "paper_a_case2", 3, [1], {}, {}, "smc")
    if policy is not None:
        object.__setattr__(episodes, "teammates", policy)
    episodes.reset(seed=0)
    assert episodes._laws is not None
    zeros = np.zeros((3, 1, 2))
    for step in range(6):
        before = copy.deepcopy(episodes.teammates)  # the state the step's law starts from
        episodes.step(zeros)
        if step == 2:
            episodes.reset(mask=np.array([True, False, False]))  # a partial reset
            continue
        internals = {k: v.copy() for k, v in episodes.teammates.last_internals.items()}
        before.act(episodes.view)  # the plain law on the same measurement
        for name, value in before.last_internals.items():
            np.testing.assert_array_equal(internals[name], value, err_msg=f"{name}, {step}")
    assert np.abs(internals["surface"]).max() > 0.0


@pytest.mark.parametrize(
    "teammates, options",
    [("lpsi_slip_estimated", {}), ("lpsi_slip_robust", {"estimated": True})],
)
def test_the_estimated_slip_laws_run_their_own_act(teammates, options):
    import baselines

    episodes = _episodes(True, "paper_b_mu07", 1, [0], {}, {}, "lpsi_slip")
    object.__setattr__(episodes, "teammates", baselines.make(teammates, **options))
    episodes.reset(seed=0)
    assert episodes._laws is None
    assert np.isfinite(episodes.step(np.zeros((1, 1, 2))).rewards).all()


def test_the_fused_step_names_a_non_finite_action_and_changes_nothing():
    episodes = _episodes(True, "paper_b_mu07", 1, None, {}, {})
    episodes.reset(seed=0)
    episodes.step(np.zeros((1, 2, 2)))
    state, steps = episodes.sim.state.copy(), episodes.sim.steps.copy()
    actions = np.zeros((1, 2, 2))
    actions[0, 1, 0] = np.nan
    with pytest.raises(ValueError, match="follower_b"):
        episodes.step(actions, names=["follower_a", "follower_b"])
    np.testing.assert_array_equal(episodes.sim.state, state)
    np.testing.assert_array_equal(episodes.sim.steps, steps)
    with pytest.raises(ValueError, match="shape"):
        episodes.step(np.zeros((1, 3, 2)))


@pytest.mark.parametrize(
    "name, changes, config",
    [
        ("paper_b_mu07", {}, {"action_delay": 2}),
        ("paper_b_mu07", {}, {"residual": "lpsi_io"}),
        ("paper_a_case1", {}, "own path"),  # kanayama on a path class of the user's own
        ("paper_b_mu07", {}, "own path"),  # leader_io too
    ],
)
def test_other_set_ups_take_the_plain_route(name, changes, config):
    from formation_env import paths

    class Wider(paths.CirclePath):  # a user's Path class: no compiled frame or reference
        pass

    episodes = _episodes(True, name, 2, None, changes, {} if config == "own path" else config)
    if config == "own path":
        episodes.leader.path = paths.PathPool([Wider(radius=7.0)])
        if hasattr(episodes.leader, "segment"):
            episodes.leader.segment = None
    episodes.reset(seed=0)
    assert episodes._laws is None
    result = episodes.step(np.zeros((2, episodes.num_followers, 2)))
    assert np.isfinite(result.observations).all()


@pytest.mark.parametrize("leader", ["leader_slip", "kanayama"])
def test_a_leader_given_its_own_path_in_a_path_family_follows_it(leader):
    import baselines

    runs = []
    for fused in (True, False):
        changes = (
            {"plant": "kinematic", "leader_policy": "kanayama"} if leader == "kanayama" else {}
        )
        episodes = _episodes(fused, "out_of_family", 6, None, changes, {})
        object.__setattr__(episodes, "leader", baselines.make(leader, path="figure_eight"))
        episodes.reset(seed=0)
        assert (episodes._laws is not None) == fused
        assert episodes.sim.path_index.max() > 0  # the family's draws, not the leader's path
        for _ in range(20):
            episodes.step(np.zeros((6, episodes.num_followers, 2)))
        runs.append(episodes.sim.state.copy())
    np.testing.assert_array_equal(*runs)
    assert np.isfinite(runs[0]).all()
    family = baselines.make(leader, path=None, scenario=get_scenario("held_out"))
    episodes = _episodes(True, "out_of_family", 6, None, changes, {})
    object.__setattr__(episodes, "leader", family)  # 22 paths against the scenario's 14: fine
    episodes.reset(seed=0)
    small = baselines.make(leader, path=None, scenario=get_scenario("paper_b_mu07"))
    small.path = type(small.path)([{"name": "circle"}, {"name": "straight"}])
    object.__setattr__(episodes, "leader", small)
    with pytest.raises(ValueError, match="path index"):
        episodes.reset(seed=0)


def test_robust_slip_law_feeds_on_the_estimator_as_built():
    import baselines

    policy = baselines.make("lpsi_slip_robust")
    with pytest.raises(AttributeError):
        policy.estimated = True  # fixed at construction: build another


def test_a_subclass_with_its_own_act_runs_that_act():
    import baselines
    from baselines.leader import LeaderIO

    class Braking(LeaderIO):
        def act(self, view):
            return np.full((view.batch_size, 1, 2), -1.0)

    episodes = _episodes(True, "paper_b_mu07", 1, None, {}, {})
    object.__setattr__(episodes, "leader", Braking(scenario=episodes.scenario))
    episodes.reset(seed=0)
    assert episodes._laws is None  # the plain route: Braking.act drives the leader
    episodes.step(np.zeros((1, 2, 2)))
    np.testing.assert_array_equal(episodes.sim.last_action[0, 0], [-1.0, -1.0])
    assert baselines.make("lpsi_io").fused_law(episodes.view, np.zeros(1, np.int64)) is not None
