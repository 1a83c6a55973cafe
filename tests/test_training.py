"""Training (SB3 PPO), saving/loading learned policies, resume, and the evaluation table."""

import json

import numpy as np
import pytest

import agents
from agents.policy import LearnedPolicy
from formation_env.observe import formation_view
from formation_env.presets import get
from formation_env.sim import BatchSim
from train.config import TrainConfig
from train.evaluate import evaluate, run_episodes
from train.run import train

# An easy task that PPO solves in seconds: one kinematic follower 2 m behind a leader driving
# straight at 1 m/s; the untrained policy (mean action 0: standing still) falls behind.
EASY = get("paper_a_case1").replace(
    name="easy",
    path={"name": "straight", "reference_speed": 1.0},
    leader_speed=1.0,
    leader_start=(0.0, 0.0, 0.0),
    parents=(0,),
    desired_distance=(2.0,),
    desired_bearing=(np.pi,),
    follower_start=({"l": 2.0, "psi": float(np.pi), "heading": 0.0, "speed": 1.0},),
    sim={"physics_dt": 0.1, "control_dt": 0.1},
    episode_length=6.0,
)


def _easy_config(tmp_path, **changes):
    EASY.save(tmp_path / "easy.yaml")
    base = dict(
        scenario=str(tmp_path / "easy.yaml"),
        timesteps=12_000,
        num_formations=16,
        seed=0,
        out=str(tmp_path / "run"),
        hyperparameters=dict(n_steps=60, batch_size=240, n_epochs=10, learning_rate=1e-3),
        eval_freq=0,
        checkpoint_freq=0,
        progress_bar=False,
        tensorboard=False,
    )
    base.update(changes)
    return TrainConfig(**base)


def _reward(policy) -> float:
    return float(run_episodes(policy, EASY, episodes=16, seed=123)["reward"].mean())


def test_short_ppo_run_learns_the_easy_task(tmp_path):
    config = _easy_config(tmp_path, timesteps=64)  # ~ one update: the untrained reference
    train(config)
    before = _reward(agents.load(tmp_path / "run" / "final_model.zip"))
    trained = _easy_config(tmp_path, out=str(tmp_path / "trained"))
    summary = train(trained)
    after = _reward(agents.load(tmp_path / "trained" / "final_model.zip"))
    assert summary["timesteps"] >= 12_000
    assert after > before + 0.3, (before, after)  # a sign flip or broken update fails this
    assert 0.0 < summary["env_time_fraction"] < 1.0


def test_save_load_gives_identical_actions_and_resume_continues(tmp_path):
    config = _easy_config(tmp_path, timesteps=2_000, eval_freq=960, eval_episodes=4)
    train(config)
    run = tmp_path / "run"
    assert (run / "best_model.zip").exists() and (run / "evaluations.json").exists()
    sim = BatchSim(EASY, batch_size=5, seed=4)
    view = formation_view(sim)
    first = agents.load(run / "final_model.zip")
    second = agents.load(run / "final_model.zip")
    first.reset(view)
    second.reset(view)
    np.testing.assert_array_equal(first.act(view), second.act(view))
    metadata = json.loads((run / "final_model.policy.json").read_text())
    assert metadata["action_type"] == "unicycle" and metadata["algo"] == "ppo"
    steps = json.loads((run / "summary.json").read_text())["timesteps"]
    resumed = train(_easy_config(tmp_path, timesteps=steps + 2_000), resume=True)
    assert resumed["resumed_from"] == steps
    assert resumed["timesteps"] >= steps + 2_000
    with pytest.raises(FileNotFoundError, match="resume"):
        train(_easy_config(tmp_path, out=str(tmp_path / "missing")), resume=True)


class _Zero:
    """A stand-in SB3 model: always the zero action."""

    def predict(self, observations, deterministic=True):
        return np.zeros((observations.shape[0], 2), dtype=np.float32), None


def test_residual_policy_with_zero_action_is_its_baseline():
    import baselines

    scenario = get("paper_b_mu07")
    sim = BatchSim(scenario, batch_size=3, seed=0)
    view = formation_view(sim)
    meta = {"algo": "ppo", "action_type": "torque", "residual": "lpsi_io"}
    residual, baseline = LearnedPolicy(_Zero(), meta), baselines.make("lpsi_io")
    residual.reset(view)
    baseline.reset(view)
    np.testing.assert_array_equal(residual.act(view), baseline.act(view))
    assert residual.name == "residual_lpsi_io"


def test_evaluation_table_shape_and_confidence_intervals():
    from scipy import stats

    results = evaluate(["lpsi_io", "itvsmc"], "held_out", episodes=6, seed=5, progress=False)
    for policy in ("lpsi_io", "itvsmc"):
        raw = results["raw"][policy]
        assert raw["procrustes"].shape == (get("held_out").max_steps, 6)
        entry = results["summary"][policy]["all"]["procrustes_mean"]
        values = raw["procrustes_mean"]
        half = stats.t.ppf(0.975, 5) * values.std(ddof=1) / np.sqrt(6)
        assert entry["mean"] == pytest.approx(values.mean())
        assert entry["ci"] == pytest.approx(half, rel=1e-3)
        assert sum(b["broken"]["n"] for b in results["summary"][policy]["by_mu"].values()) == 6
    # the same episodes for every policy: same friction draws
    np.testing.assert_array_equal(results["raw"]["lpsi_io"]["mu"], results["raw"]["itvsmc"]["mu"])
    from train import report

    text = report.markdown(results)
    assert text.count("| `lpsi_io` |") == 1 + len(results["summary"]["lpsi_io"]["by_mu"])


def test_t_quantile_matches_scipy():
    from scipy import stats

    from train.evaluate import t_quantile

    for dof in (1, 2, 5, 29, 30, 31, 50, 100, 1000):
        assert t_quantile(dof) == pytest.approx(stats.t.ppf(0.975, dof), rel=2e-3)


def test_bad_config_names_the_field(tmp_path):
    with pytest.raises(ValueError, match="TrainConfig.algo"):
        TrainConfig(algo="dqn")
    with pytest.raises(ValueError, match="unknown field"):
        TrainConfig.from_dict({"learning_rat": 1e-3})
    with pytest.raises(ValueError, match="TrainConfig.timesteps"):
        TrainConfig(timesteps=0)


class _Recorder(_Zero):
    def predict(self, observations, deterministic=True):
        self.seen = observations.copy()
        return super().predict(observations, deterministic)


def test_learned_policy_sees_the_environments_observation():
    from formation_env.episode import EnvConfig, FormationEpisodes

    scenario = get("paper_b_mu07")
    config = EnvConfig(residual="lpsi_io", slip_signals=True)
    episodes = FormationEpisodes(scenario, batch_size=2, config=config)
    observations = episodes.reset(seed=1)
    model = _Recorder()
    meta = {"algo": "ppo", "action_type": "torque", "residual": "lpsi_io", "slip_signals": True}
    policy = LearnedPolicy(model, meta)
    policy.reset(episodes.view)
    policy.act(episodes.view)
    assert observations.shape[-1] == 19 + 3 + 2
    np.testing.assert_array_equal(model.seen, observations.reshape(-1, observations.shape[-1]))


def test_cli_train_then_evaluate(tmp_path, capsys):
    from train.command import main

    EASY.save(tmp_path / "easy.yaml")
    config = {
        "scenario": str(tmp_path / "easy.yaml"),
        "timesteps": 960,
        "num_formations": 4,
        "hyperparameters": {"n_steps": 60, "batch_size": 120},
        "eval_freq": 0,
        "checkpoint_freq": 0,
        "tensorboard": False,
    }
    import yaml

    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config))
    out = tmp_path / "run"
    assert main(["train", "--config", str(tmp_path / "config.yaml"), "--out", str(out),
                 "--no-progress"]) == 0  # fmt: skip
    assert json.loads((out / "summary.json").read_text())["timesteps"] >= 960
    model = str(out / "final_model.zip")
    folder = tmp_path / "evaluation"
    scenario = str(tmp_path / "easy.yaml")
    assert main(["evaluate", "--policies", f"lpsi_kinematic,{model}", "--scenarios", scenario,
                 "--episodes", "3", "--out", str(folder)]) == 0  # fmt: skip
    results = json.loads((folder / "results.json").read_text())
    assert results["policies"] == ["lpsi_kinematic", model]
    assert len(results["per_episode"][model]["procrustes_mean"]) == 3
    assert (folder / "metric_vs_mu.png").stat().st_size > 1000
    assert "| `lpsi_kinematic` |" in (folder / "results.md").read_text()


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train_save_and_load(tmp_path, algo):
    config = _easy_config(
        tmp_path,
        algo=algo,
        timesteps=600,
        hyperparameters={"learning_starts": 200, "buffer_size": 5_000, "batch_size": 64},
    )
    summary = train(config)
    assert summary["timesteps"] >= 600
    policy = agents.load(tmp_path / "run" / "final_model.zip")
    assert json.loads((tmp_path / "run" / "final_model.policy.json").read_text())["algo"] == algo
    sim = BatchSim(EASY, batch_size=3, seed=0)
    view = formation_view(sim)
    policy.reset(view)
    action = policy.act(view)
    assert action.shape == (3, 1, 2) and np.isfinite(action).all()


def _shipped_against(model: str, law: str, episodes: int) -> tuple[dict, dict]:
    """A shipped model (agents/pretrained/) and a baseline on the same slippery held-out
    episodes (μ 0.25–0.4, seed 30000)."""
    import dataclasses
    from pathlib import Path

    import baselines

    shipped = Path(agents.__file__).parent / "pretrained" / model
    held_out = get("held_out")
    slippery = held_out.replace(
        randomization=dataclasses.replace(held_out.randomization, mu_range=(0.25, 0.4))
    )
    learned = run_episodes(agents.load(shipped), slippery, episodes=episodes, seed=30_000)
    classical = run_episodes(baselines.make(law), slippery, episodes=episodes, seed=30_000)
    np.testing.assert_array_equal(learned["mu"], classical["mu"])  # the same episodes
    return learned, classical


def test_shipped_model_beats_lpsi_io_on_slippery_held_out_ground():
    """agents/pretrained/ppo_unicycle.zip (docs/training.md) vs the slip-unaware lpsi_io."""
    learned, classical = _shipped_against("ppo_unicycle.zip", "lpsi_io", 24)
    assert learned["procrustes_mean"].mean() < 0.5 * classical["procrustes_mean"].mean()
    assert learned["broken"].sum() <= classical["broken"].sum()


def test_shipped_es_follower_beats_lpsi_kinematic_on_slippery_held_out_ground():
    """agents/pretrained/es_residual_lpsi_kinematic.npz (docs/training.md) vs the strongest
    classical law, on 32 fixed slippery held-out episodes (measured: better on 28 of 32,
    Wilcoxon p = 0.0002, mean 0.101 vs 0.121 m, none broken)."""
    from train.paired import compare

    learned, classical = _shipped_against("es_residual_lpsi_kinematic.npz", "lpsi_kinematic", 32)
    paired = compare(classical["procrustes_mean"], learned["procrustes_mean"])
    assert paired["better_share"] >= 0.75 and paired["wilcoxon_p"] < 0.01
    assert learned["procrustes_mean"].mean() < classical["procrustes_mean"].mean()
    assert learned["broken"].sum() <= classical["broken"].sum()
