"""formation-env as a BenchMARL task (MAPPO, IPPO, MASAC, … on ``formation_v0``).

BenchMARL (https://github.com/facebookresearch/BenchMARL) runs its algorithms on TorchRL
environments described by a :class:`benchmarl.environments.common.TaskClass`. This one wraps
:func:`formation_env.parallel_env` in TorchRL's ``PettingZooWrapper`` with the global
``state()`` (so a centralised critic, MAPPO's, can read it), continuous actions, every
follower in one group ``"followers"`` (parameter sharing is BenchMARL's
``share_policy_params``):

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from train.benchmarl_task import FormationTask

    task = FormationTask("random", {"max_cycles": 500})
    experiment = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
                            model_config=MlpConfig.get_from_yaml(),
                            critic_model_config=MlpConfig.get_from_yaml(),
                            seed=0, config=ExperimentConfig.get_from_yaml())
    experiment.run()

``config`` holds the keyword arguments of :func:`formation_env.parallel_env` (Scenario fields
and env options; ``max_cycles``, the episode length in env steps, is what BenchMARL's
evaluation rollouts are bounded by). BenchMARL 1.5 pins torchrl < 0.12: install it in its own
environment (docs/distributed.md, "BenchMARL").
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase, PettingZooWrapper

import formation_env

GROUP = "followers"


class FormationTask(TaskClass):
    """A formation-env scenario (a preset name or a file) as a BenchMARL task."""

    def __init__(self, name: str = "random", config: dict[str, Any] | None = None) -> None:
        config = dict(config or {})
        config.setdefault("max_cycles", formation_env.get_scenario(name).max_steps)
        super().__init__(name, config)

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("FormationTask: the followers' actions are continuous only")
        name, config = self.name, copy.deepcopy(self.config)

        def make() -> EnvBase:
            env = formation_env.parallel_env(name, **config)
            return PettingZooWrapper(
                env, return_state=True, group_map={GROUP: list(env.possible_agents)},
                categorical_actions=False, seed=seed, device=device,
            )  # fmt: skip

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(self.config["max_cycles"])

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def _group_entries(self, env: EnvBase, key: str) -> Composite:
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for entry in list(spec[group].keys()):
                if entry != key:
                    del spec[group][entry]
        if "state" in spec.keys():
            del spec["state"]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._group_entries(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return self._group_entries(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "formation_env"
