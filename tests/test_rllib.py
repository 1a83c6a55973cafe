"""`formation train --backend rllib`: Ray RLlib's PPO over the batched simulator (the `rllib`
extra), its checkpoint, resume, and the exported follower that agents.load scores."""

import json
import sys

import numpy as np
import pytest

ray = pytest.importorskip(
    "ray", reason="Ray RLlib is not installed: pip install -e '.[rllib]' (CI installs it)"
)
torch = pytest.importorskip("torch")
from gymnasium import spaces  # noqa: E402
from ray.rllib.core.columns import Columns  # noqa: E402

import agents  # noqa: E402
from formation_env.episode import FormationEpisodes  # noqa: E402
from formation_env.presets import get as get_scenario  # noqa: E402
from train.command import main  # noqa: E402
from train.rllib.config import RLlibConfig  # noqa: E402
from train.rllib.export import actor_mlp  # noqa: E402
from train.rllib.module import FollowerPPOModule  # noqa: E402
from train.rllib.run import train_rllib  # noqa: E402

TINY = dict(
    num_formations=4,
    rollout_fragment_length=8,
    minibatch_size=32,
    num_epochs=1,
    hidden=[16],
    eval_episodes=2,
    checkpoint_every=2,
)


def _module(centralised: bool, local: int = 5, followers: int = 2) -> FollowerPPOModule:
    size = local * (1 + followers) if centralised else local
    return FollowerPPOModule(
        observation_space=spaces.Box(-1e6, 1e6, (size,), np.float32),
        action_space=spaces.Box(-1.0, 1.0, (2,), np.float32),
        model_config={"actor_inputs": local, "centralised_critic": centralised, "hidden": [8]},
    )


def test_a_centralised_critic_reads_the_global_state_and_the_actor_does_not():
    torch.manual_seed(0)
    module = _module(centralised=True)
    assert module.critic[0].in_features == 15 and module.actor[0].in_features == 5
    observations = torch.randn(6, 15)
    other = observations.clone()
    other[:, 5:] += 1.0  # the formation's global state changes, the slot's own does not
    values = module.compute_values({Columns.OBS: observations})
    assert values.shape == (6,)
    assert not torch.allclose(values, module.compute_values({Columns.OBS: other}))
    actions = module.forward_inference({Columns.OBS: observations})[Columns.ACTION_DIST_INPUTS]
    assert actions.shape == (6, 4)  # mean and log std of the 2 actions
    assert torch.equal(
        actions, module.forward_inference({Columns.OBS: other})[Columns.ACTION_DIST_INPUTS]
    )


def test_an_independent_critic_reads_the_slots_own_observation():
    module = _module(centralised=False)
    assert module.critic[0].in_features == 5 and module.observation_space.shape == (5,)
    assert module.compute_values({Columns.OBS: torch.randn(3, 5)}).shape == (3,)


def test_actor_inputs_out_of_range_is_named():
    with pytest.raises(ValueError, match=r"actor_inputs = 9 must be in \[1, 5\]"):
        FollowerPPOModule(
            observation_space=spaces.Box(-1, 1, (5,), np.float32),
            action_space=spaces.Box(-1.0, 1.0, (2,), np.float32),
            model_config={"actor_inputs": 9},
        )


def test_the_exported_actor_is_the_modules_mean():
    torch.manual_seed(1)
    module = _module(True)
    observations = torch.randn(7, module.observation_space.shape[0])
    inputs = module.forward_inference({Columns.OBS: observations})[Columns.ACTION_DIST_INPUTS]
    exported, _ = actor_mlp(module).predict(observations[:, :5].numpy())
    np.testing.assert_allclose(exported, inputs[:, :2].detach().numpy(), rtol=1e-5, atol=1e-6)


def test_train_checkpoint_resume_and_export_mappo(tmp_path):
    # episodes of 0.3 s end within the run, so that episode metrics are recorded
    env = {"action_type": "unicycle", "slip_signals": True, "episode_length": 0.3}
    config = RLlibConfig(**TINY, timesteps=200, centralised_critic=True, out=str(tmp_path), env=env)
    summary = train_rllib(config)
    assert (tmp_path / "checkpoint").is_dir()
    assert summary["timesteps"] >= 200 and summary["iterations"] >= 4  # 64 slot steps each
    lines = [json.loads(line) for line in (tmp_path / "progress.jsonl").read_text().splitlines()]
    assert [line["iteration"] for line in lines] == list(range(1, len(lines) + 1))
    assert all(np.isfinite(line["vf_loss"]) for line in lines)
    assert any(line["episode_return_mean"] is not None for line in lines)
    assert json.loads((tmp_path / "evaluations.json").read_text())[-1]["timesteps"] == 256
    sidecar = json.loads((tmp_path / "policy.policy.json").read_text())
    assert sidecar["algo"] == "rllib_ppo" and sidecar["centralised_critic"] is True

    # the export acts on the environment through the same Policy protocol as SB3 models
    policy = agents.load(tmp_path)  # the run folder: its policy.npz
    episodes = FormationEpisodes(get_scenario("random"), 3)
    episodes.reset(seed=0)
    policy.reset(episodes.view)
    actions = policy.act(episodes.view)
    assert actions.shape == (3, episodes.num_followers, 2) and np.isfinite(actions).all()
    assert np.abs(actions).max() > 0
    exported = np.load(tmp_path / "policy.npz")["weight_0"].copy()

    # resume: the checkpoint's weights come back (nothing left to train exports them as they
    # were), then training goes on from the recorded total
    assert train_rllib(config, resume=True)["trained_steps"] == 0
    np.testing.assert_array_equal(np.load(tmp_path / "policy.npz")["weight_0"], exported)
    config.timesteps = 300
    resumed = train_rllib(config, resume=True)
    assert resumed["resumed_from"] == 256 and resumed["timesteps"] == 320
    assert json.loads((tmp_path / "progress.jsonl").read_text().splitlines()[-1])["iteration"] == 5
    assert not np.array_equal(np.load(tmp_path / "policy.npz")["weight_0"], exported)


def test_rllibs_own_pettingzoo_wrapper_steps_and_renders_the_parallel_env():
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    import formation_env

    env = ParallelPettingZooEnv(formation_env.parallel_env("random", render_mode="rgb_array"))
    observations, _ = env.reset(seed=0)
    assert set(observations) == {"follower_0", "follower_1"}
    observations, rewards, terminated, truncated, infos = env.step(env.action_space.sample())
    assert set(rewards) == {"follower_0", "follower_1"} and terminated["__all__"] is False
    assert all(np.isfinite(r) for r in rewards.values())
    frame = env.render()  # the wrapper passes render_mode positionally
    assert frame.ndim == 3 and frame.shape[-1] == 3


def test_cli_refuses_what_rllib_cannot_do(tmp_path, capsys):
    assert main(["train", "--backend", "rllib", "--algo", "sac", "--out", str(tmp_path)]) == 1
    assert "--backend rllib trains PPO only" in capsys.readouterr().err
    assert main(["train", "--centralised-critic", "--out", str(tmp_path)]) == 1
    assert "--centralised-critic: only with --backend rllib" in capsys.readouterr().err
    with pytest.raises(FileNotFoundError, match="no .*checkpoint to continue from"):
        train_rllib(RLlibConfig(out=str(tmp_path / "none")), resume=True)


def test_cli_says_how_to_install_ray_when_it_is_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    assert main(["train", "--backend", "rllib", "--out", str(tmp_path)]) == 1
    assert 'needs Ray RLlib: pip install -e ".[rllib]"' in capsys.readouterr().err


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match=r"RLlibConfig.env_runners = -1 must be an integer >= 0"):
        RLlibConfig(env_runners=-1)
    with pytest.raises(ValueError, match=r"RLlibConfig.gamma = 1.5 must be in \(0, 1\]"):
        RLlibConfig(gamma=1.5)
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['runners'\]"):
        RLlibConfig.from_dict({"runners": 2})


@pytest.mark.slow
def test_two_remote_env_runners_train(tmp_path):
    config = RLlibConfig(**TINY, timesteps=256, env_runners=2, out=str(tmp_path))
    summary = train_rllib(config)
    assert summary["env_runners"] == 2 and summary["timesteps"] >= 256
    assert agents.load(tmp_path / "policy.npz").model.observation_space.shape == (22,)
