"""The training progress bar counts the timesteps a run really takes (whole rollouts)."""

from types import SimpleNamespace

from train.progress import planned_timesteps


def test_on_policy_runs_round_up_to_whole_rollouts():
    ppo = SimpleNamespace(n_steps=64, n_envs=256)  # the defaults: 16,384 samples a rollout
    assert planned_timesteps(ppo, 50_000) == 65_536  # what SB3's own bar overshot to
    assert planned_timesteps(ppo, 16_384) == 16_384
    assert planned_timesteps(ppo, 0) == 0


def test_off_policy_runs_round_up_to_whole_collection_rounds():
    sac = SimpleNamespace(n_envs=256, train_freq=SimpleNamespace(frequency=2))
    assert planned_timesteps(sac, 1_000) == 1_024
