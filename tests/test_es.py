"""Evolution strategies on paired episodes (train/es.py): the repeated draws that pair the
perturbations, the batched population's networks, a start that IS the baseline, and a saved
follower that acts as the trainer scored it."""

import json

import numpy as np
import pytest

import agents
from agents.exported import MLPModel
from agents.model_files import ModelFileError
from formation_env.episode import EnvConfig
from formation_env.presets import get as get_scenario
from formation_env.reward import RewardWeights
from formation_env.scenario import Randomization
from formation_env.sim import BatchSim
from train.es import (
    ESConfig,
    MLPPopulation,
    PairedEpisodes,
    centred_ranks,
    train,
    training_families,
)
from train.evaluate import run_episodes

RESIDUAL = EnvConfig(action_type="unicycle", slip_signals=True, residual="lpsi_kinematic",
                     residual_scale=0.5)  # fmt: skip


def test_repeat_gives_every_block_the_same_episodes_as_a_batch_of_that_size():
    scenario = get_scenario("out_of_family")  # paths, μ, ice, speeds, masses, starts all drawn
    sim = BatchSim(scenario, 12, seed=3)
    sim.reset(seed=3, repeat=4)
    alone = BatchSim(scenario, 4, seed=3)
    for copy in range(3):
        block = slice(4 * copy, 4 * copy + 4)
        for name in ("full_state", "mu", "params", "base_mu", "leader_speed", "path_index",
                     "ice_patches"):  # fmt: skip
            np.testing.assert_array_equal(getattr(sim, name)[block], getattr(alone, name), name)
    assert len(set(sim.base_mu[:4])) == 4  # the four episodes differ from each other


@pytest.mark.parametrize("repeat", [0, 5, 2.0])
def test_repeat_must_divide_the_batch(repeat):
    sim = BatchSim(get_scenario("random"), 8, seed=0)
    with pytest.raises(ValueError, match="repeat"):
        sim.reset(repeat=repeat)
    with pytest.raises(ValueError, match="mask"):
        sim.reset(repeat=4, mask=np.ones(8, dtype=bool))


def test_population_members_are_the_exported_networks():
    population = MLPPopulation(5, (7, 6))
    rng = np.random.default_rng(0)
    theta = rng.normal(size=(3, population.size))
    x = rng.normal(size=(3, 4, 5))
    out = population.forward(theta, x)
    for m in range(3):
        layers = population.layers(theta[m : m + 1])
        (w0, b0), (w1, b1), (w2, b2) = [(w[0], b[0]) for w, b in layers]
        expected = np.tanh(np.tanh(x[m] @ w0.T + b0) @ w1.T + b1) @ w2.T + b2
        np.testing.assert_allclose(out[m], expected, rtol=1e-12)
        np.testing.assert_allclose(population.export(theta[m]).predict(x[m])[0], expected)
    start = population.initial(rng)
    assert np.abs(population.forward(start[None], x[:1])).max() == 0.0  # the baseline's action
    assert np.abs(start).max() > 0  # hidden layers are not zero: the output layer can learn


def test_centred_ranks_ignore_the_size_of_an_outlier():
    a = centred_ranks(np.array([-0.3, -0.2, -50.0, -0.1]))
    np.testing.assert_allclose(a, [-1 / 6, 1 / 6, -0.5, 0.5], atol=1e-12)
    np.testing.assert_array_equal(a, centred_ranks(np.array([-0.3, -0.2, -0.4, -0.1])))


def test_the_start_scores_what_the_baseline_scores_on_the_same_episodes():
    scenario = get_scenario("random").replace(episode_length=4.0)
    paired = PairedEpisodes(scenario, RESIDUAL, members=3, episodes=5)
    population = MLPPopulation(paired.run.observation_size, (8,))
    start = population.initial(np.random.default_rng(0))
    result = paired.returns(population, np.stack([start] * 3), (0.0, 1.0), seed=11)
    baseline = run_episodes(agents.resolve("lpsi_kinematic"), scenario, 5, seed=11)
    for member in range(3):  # every member's block holds the evaluator's episodes of seed 11
        assert result["procrustes"][member] == pytest.approx(  # the evaluator keeps float32
            baseline["procrustes_mean"].mean(), rel=1e-6
        )
        # a residual learner's effort term is on its own (zero) action, not the baseline's
        effort = RewardWeights().effort * baseline["effort"].mean()
        assert not baseline["broken"].any()
        assert result["reward"][member] - effort == pytest.approx(baseline["reward"].mean())


NARROW = {"desired_distance": (3.0, 3.0), "desired_bearing": (2.8, -2.8)}


def test_unpaired_members_get_their_own_episodes():
    scenario = get_scenario("random").replace(episode_length=1.0)
    paired = PairedEpisodes(scenario, RESIDUAL, members=3, episodes=2)
    population = MLPPopulation(paired.run.observation_size, (4,))
    same = np.stack([population.initial(np.random.default_rng(0))] * 3)
    together = paired.returns(population, same, (0.0, 1.0), seed=5)["reward"]
    apart = paired.returns(population, same, (0.0, 1.0), seed=5, paired=False)["reward"]
    assert len(set(together.tolist())) == 1 and len(set(apart.tolist())) == 3


def test_a_saved_follower_acts_as_the_trainer_scored_it(tmp_path):
    config = ESConfig(
        scenario="random", formations=({}, NARROW), episode_length=3.0, hidden=(8,), pairs=2,
        episodes=3, generations=3, sigma=0.5, validation_episodes=6, validation_every=1,
        out=str(tmp_path), progress_bar=False, time_limit_minutes=None,
    )  # fmt: skip
    summary = train(config)
    assert 0 < summary["share_env"] < 1 and 0 < summary["share_policy"] < summary["share_env"]
    history = json.loads((tmp_path / "evaluations.json").read_text())
    assert [row["generation"] for row in history] == [0, 1, 2, 3]
    policy = agents.load(tmp_path / "final_model.npz")
    assert policy.metadata["algo"] == "es" and policy.residual is not None
    assert "out" not in policy.metadata["es"]  # where it was written is not the model's
    base = get_scenario("random").replace(episode_length=3.0)
    scored = [  # formation k's validation episodes are those of seed validation_seed + k
        run_episodes(policy, scenario, 6, seed=config.validation_seed + k)["procrustes_mean"]
        for k, scenario in enumerate([base, base.replace(**NARROW)])
    ]
    # the trainer's number for the final θ (float32 observations in the loaded policy)
    assert np.mean(scored) == pytest.approx(history[-1]["procrustes_mean"], rel=1e-4)
    assert history[-1]["procrustes_mean"] != history[0]["procrustes_mean"]  # σ = 0.5 moved it


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="ESConfig.pairs = 0"):
        ESConfig(pairs=0)
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['pair'\]"):
        ESConfig.from_dict({"algo": "es", "pair": 3})
    with pytest.raises(ValueError, match="ESConfig.sigma"):
        ESConfig(sigma=-1.0)
    # noise drawn per formation would give the members of a pair different episodes
    with pytest.raises(ValueError, match="observation_noise: the noise is drawn per formation"):
        training_families(ESConfig(env={**ESConfig().env, "observation_noise": 0.01}))
    with pytest.raises(ValueError, match="residual 'lpsi_slip_estimated' .draws its own"):
        training_families(ESConfig(env={"residual": "lpsi_slip_estimated"}))
    assert ESConfig.from_dict({"formations": [NARROW]}).formations == (NARROW,)


def test_a_short_run_improves_on_its_baseline(tmp_path):
    """One follower on a straight line from scattered starts (kinematic plant, 0.1 s steps):
    20 generations of paired ES beat lpsi_kinematic's reward on the validation episodes
    (measured: -0.1306 -> -0.1098 per step)."""
    easy = get_scenario("paper_a_case1").replace(
        name="easy", path={"name": "straight", "reference_speed": 1.0}, leader_speed=1.0,
        parents=(0,), desired_distance=(2.0,), desired_bearing=(np.pi,),
        follower_start=({"l": 2.0, "psi": float(np.pi), "heading": 0.0, "speed": 1.0},),
        sim={"physics_dt": 0.1, "control_dt": 0.1}, episode_length=6.0,
        randomization=Randomization(position_noise=0.8, heading_noise=0.3),
    )  # fmt: skip
    easy.save(tmp_path / "easy.yaml")
    config = ESConfig(
        scenario=str(tmp_path / "easy.yaml"), formations=(), episode_length=None, hidden=(16,),
        pairs=4, episodes=8, generations=20, sigma=0.05, learning_rate=0.05,
        validation_episodes=16, validation_every=5, out=str(tmp_path / "run"),
        progress_bar=False, time_limit_minutes=None,
    )  # fmt: skip
    train(config)
    history = json.loads((tmp_path / "run" / "evaluations.json").read_text())
    assert history[-1]["reward"] > history[0]["reward"] + 0.01
    assert history[-1]["broken"] == 0.0


def test_cli_trains_es_from_a_config_and_refuses_its_sb3_flags(tmp_path, capsys, monkeypatch):
    import sys

    import yaml

    from train.command import main

    for library in ("torch", "stable_baselines3"):  # ES needs neither: the core install runs it
        monkeypatch.setitem(sys.modules, library, None)

    config = {"algo": "es", "scenario": "random", "formations": [], "episode_length": 2.0,
              "hidden": [4], "pairs": 1, "episodes": 2, "generations": 2,
              "validation_episodes": 2, "time_limit_minutes": None}  # fmt: skip
    (tmp_path / "es.yaml").write_text(yaml.safe_dump(config))
    out = tmp_path / "run"
    assert main(["train", "--config", str(tmp_path / "es.yaml"), "--out", str(out),
                 "--no-progress"]) == 0  # fmt: skip
    assert json.loads((out / "summary.json").read_text())["generations"] == 2
    assert agents.load(out / "es_model.npz").metadata["es"]["pairs"] == 1
    assert main(["train", "--algo", "es", "--timesteps", "10", "--out", str(out)]) == 1
    assert "--timesteps: not with --algo es" in capsys.readouterr().err
    assert main(["train", "--timesteps", "10", "--out", str(out)]) == 1  # the old PPO habit
    assert "the default algorithm is es: pass --algo ppo" in capsys.readouterr().err
    assert main(["train", "--backend", "rllib", "--minutes", "1", "--out", str(out)]) == 1
    assert "--minutes: not with --backend rllib" in capsys.readouterr().err


def _crossing(tmp_path):
    """Two followers 2 m behind the leader, slots 0.95 m apart, starts scattered by 1 m: the
    baseline's followers collide in a third of the episodes."""
    bearing = 2.9
    crossing = get_scenario("paper_a_case1").replace(
        name="crossing", path={"name": "straight", "reference_speed": 1.0}, leader_speed=1.0,
        parents=(0, 0), desired_distance=(2.0, 2.0), desired_bearing=(bearing, -bearing),
        follower_start=({"l": 2.0, "psi": bearing, "heading": 0.0, "speed": 1.0},
                        {"l": 2.0, "psi": -bearing, "heading": 0.0, "speed": 1.0}),
        sim={"physics_dt": 0.1, "control_dt": 0.1}, episode_length=8.0, collision_radius=0.3,
        randomization=Randomization(position_noise=1.0, heading_noise=0.3),
    )  # fmt: skip
    crossing.save(tmp_path / "crossing.yaml")
    return str(tmp_path / "crossing.yaml")


def test_seeing_the_neighbours_makes_collisions_avoidable(tmp_path):
    """The same 100 generations with and without the nearest robot observed: measured 34% of
    the validation episodes ending in a collision at the start, 35% without and 16% with."""
    scenario = _crossing(tmp_path)
    broken = {}
    for k in (0, 1):
        config = ESConfig(
            scenario=scenario, formations=(), episode_length=None, hidden=(16,), pairs=8,
            episodes=16, generations=100, sigma=0.05, learning_rate=0.03,
            validation_episodes=128, validation_every=100, out=str(tmp_path / f"k{k}"),
            progress_bar=False, time_limit_minutes=None, neighbours=k, anchored=False,
            env={"action_type": "unicycle", "residual": "lpsi_kinematic", "residual_scale": 0.5},
        )  # fmt: skip
        train(config)
        history = json.loads((tmp_path / f"k{k}" / "evaluations.json").read_text())
        broken[k] = (history[0]["broken"], history[-1]["broken"])
    assert broken[0][0] == broken[1][0] > 0.25  # the same start: the baseline collides often
    assert broken[1][1] < broken[0][1] - 0.1
    assert broken[1][1] < broken[1][0] - 0.1
    policy = agents.load(tmp_path / "k1" / "final_model.npz")  # rebuilt with its neighbour term
    assert [t.name for t in policy.extra_observations] == ["neighbour"]
    seen = run_episodes(policy, get_scenario(scenario), 128, seed=ESConfig().validation_seed)
    assert seen["broken"].mean() == pytest.approx(broken[1][1])


def test_an_anchored_residual_is_zero_on_the_anchor_and_survives_export(tmp_path):
    population = MLPPopulation(5, (6,))
    rng = np.random.default_rng(3)
    theta = rng.normal(size=(2, population.size))
    population.anchor = np.array([0, 2]), np.array([0.5, -1.0])
    x = rng.normal(size=(2, 7, 5))
    on_anchor = x.copy()
    on_anchor[..., [0, 2]] = [0.5, -1.0]
    assert np.abs(population.forward(theta, on_anchor)).max() < 1e-12  # whatever the rest
    assert np.abs(population.forward(theta, x)).min() > 0
    model = population.export(theta[1])
    model.save(tmp_path / "m.npz")
    loaded = MLPModel.load(tmp_path / "m.npz")
    np.testing.assert_allclose(loaded.predict(x[1])[0], population.forward(theta, x)[1])
    np.savez(tmp_path / "bad.npz", **{k: v for k, v in np.load(tmp_path / "m.npz").items()
                                      if k != "anchor_value"})  # fmt: skip
    with pytest.raises(ModelFileError, match="only one of anchor_index and anchor_value"):
        MLPModel.load(tmp_path / "bad.npz")


def test_the_first_generation_explores_near_the_baseline():
    """θ₀ ± σε at the default σ on seeded episodes: every member's reward within 25 % of the
    law's, their mean within 6 % (measured: at most 13 %, mean -2.6 %)."""
    sigma = ESConfig().sigma
    scenario = get_scenario("random").replace(episode_length=6.0)
    paired = PairedEpisodes(scenario, RESIDUAL, members=9, episodes=8)
    population = MLPPopulation(paired.run.observation_size, (32, 32))
    rng = np.random.default_rng(0)
    start = population.initial(rng)
    seen = paired.returns(population, np.stack([start] * 9), (0.0, 1.0), seed=4, record=True)
    statistics = seen["observations"].mean(0), np.sqrt(seen["observations"].var(0) + 1e-8)
    noise = rng.standard_normal((4, population.size))
    thetas = np.concatenate([start[None], start + sigma * noise, start - sigma * noise])
    reward = paired.returns(population, thetas, statistics, seed=4)["reward"]
    assert reward[0] == pytest.approx(seen["reward"][0])  # θ₀ is the law
    relative = (reward[1:] - reward[0]) / abs(reward[0])
    assert np.abs(relative).max() < 0.25 and abs(relative.mean()) < 0.06
    assert np.abs(relative).max() > 0.005  # the perturbations do act


def test_worker_processes_change_nothing_but_the_speed(tmp_path):
    import numba

    threads = numba.get_num_threads()
    histories = {}
    for workers in (1, 2):
        config = ESConfig(
            scenario="random", formations=({}, NARROW), episode_length=1.0, hidden=(4,),
            pairs=2, episodes=2, generations=2, validation_episodes=2, validation_every=1,
            out=str(tmp_path / f"w{workers}"), progress_bar=False, time_limit_minutes=None,
            workers=workers,
        )  # fmt: skip
        train(config)
        history = json.loads((tmp_path / f"w{workers}" / "evaluations.json").read_text())
        histories[workers] = [(row["reward"], row["procrustes_mean"]) for row in history]
    assert histories[1] == histories[2]  # the same members on the same episodes, bit for bit
    assert histories[1][-1] != histories[1][0]
    assert numba.get_num_threads() == threads  # one kernel thread beside the workers, restored
    with pytest.raises(ValueError, match="ESConfig.workers = 3 must be a positive integer"):
        ESConfig(pairs=2, workers=3)
