"""BenchMARL runs its algorithms on formation-env (train/benchmarl_task.py).

BenchMARL 1.5 pins torchrl < 0.12 while the ``marl`` extra is tested with torchrl 0.15, so the
two live in separate environments: ``.ci/run`` runs this file in its own environment with the
``benchmarl`` extra. Without BenchMARL installed it skips and says so.
"""

import csv
import math

import pytest

benchmarl = pytest.importorskip(
    "benchmarl", reason="BenchMARL is not installed: pip install -e '.[test,benchmarl]' in an "
    "environment without the marl extra (BenchMARL pins torchrl < 0.12)"
)  # fmt: skip

from benchmarl.algorithms import IppoConfig, MappoConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

from train.benchmarl_task import GROUP, FormationTask  # noqa: E402


def _config(folder):
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters = 2
    config.on_policy_collected_frames_per_batch = 400
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_n_minibatch_iters = 2
    config.on_policy_minibatch_size = 100
    config.evaluation = False
    config.render = False
    config.loggers = ["csv"]
    config.save_folder = str(folder)
    return config


def test_the_task_describes_the_env_to_benchmarl():
    task = FormationTask("random", {"max_cycles": 50, "action_type": "unicycle"})
    env = task.get_env_fun(1, True, 0, "cpu")()
    assert task.group_map(env) == {GROUP: ["follower_0", "follower_1"]}
    observation = task.observation_spec(env)[GROUP, "observation"]
    assert tuple(observation.shape) == (2, 19)
    assert tuple(task.state_spec(env)["state"].shape)[-1] > 0  # the centralised critic's input
    assert tuple(task.action_spec(env)[GROUP, "action"].shape) == (2, 2)
    assert task.max_steps(env) == 50
    with pytest.raises(ValueError, match="continuous"):
        task.get_env_fun(1, False, 0, "cpu")


@pytest.mark.parametrize("algorithm", [MappoConfig, IppoConfig], ids=["mappo", "ippo"])
def test_an_algorithm_trains_for_two_iterations(tmp_path, algorithm):
    task = FormationTask("random", {"max_cycles": 100, "action_type": "unicycle"})
    experiment = Experiment(
        task=task, algorithm_config=algorithm.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
        seed=0, config=_config(tmp_path),
    )  # fmt: skip
    experiment.run()
    assert experiment.n_iters_performed == 2
    assert experiment.total_frames == 800
    logged = sorted(tmp_path.rglob("*reward_episode_reward_mean*.csv"))
    assert logged, sorted(p.name for p in tmp_path.rglob("*.csv"))
    with logged[0].open() as handle:
        values = [float(row[-1]) for row in csv.reader(handle)]
    assert values and all(math.isfinite(v) and v < 0 for v in values)  # rewards are penalties
