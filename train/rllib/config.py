"""What ``formation train --backend rllib`` does: one dataclass, and the RLlib ``PPOConfig`` it
builds (new API stack: RLModule + Learner + SingleAgentEnvRunner).

Each env runner steps ``num_formations`` formations in ONE BatchSim, exposed to RLlib as a
Gymnasium VectorEnv of B·F follower slots (:mod:`formation_env.slot_vector`); every slot is a
sample of the one shared follower policy (IPPO with parameter sharing is single-agent PPO over
the slots). ``centralised_critic`` makes it MAPPO: the critic also reads the formation's global
state, every follower's observation and the env's ``state()``
(:class:`train.rllib.module.FollowerPPOModule`, :mod:`formation_env.slot_vector`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


@dataclass
class RLlibConfig:
    """Defaults: a short run that learns on 2 cores; every count is an integer."""

    scenario: str = "random"
    timesteps: int = 2_000_000
    """Total sampled steps, counted per follower slot (as ``formation train`` counts them)."""
    num_formations: int = 64
    """Formations per env runner, in one BatchSim (× followers = slots per runner)."""
    env_runners: int = 0
    """Remote env runners (Ray actors, one CPU each); 0: the driver samples itself."""
    centralised_critic: bool = False
    """MAPPO: the critic reads every follower's observation of the formation (its state)."""
    address: str | None = None
    """A running Ray cluster to join (``ray.init(address=…)``, e.g. "auto" or
    "ray://head:10001"); None: start Ray on this machine."""
    seed: int = 0
    out: str = "runs/rllib"
    env: dict[str, Any] = field(
        default_factory=lambda: {"action_type": "unicycle", "slip_signals": True}
    )
    """EnvConfig options and Scenario overrides (as ``formation train``'s ``env``)."""
    rollout_fragment_length: int = 64
    """Steps each runner samples per slot per iteration (train batch = slots × this)."""
    minibatch_size: int = 4096
    num_epochs: int = 5
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_param: float = 0.2
    hidden: list[int] = field(default_factory=lambda: [64, 64])
    log_std_init: float = -0.5
    reward_scale: float = 0.01
    """The env's rewards are multiplied by this for learning (what VecNormalize's reward
    scaling does for SB3; a broken formation's penalty is thousands, a step's a few units)."""
    checkpoint_every: int = 10
    """Iterations between checkpoints and held-out evaluations (0: only at the end)."""
    eval_scenario: str = "held_out"
    eval_episodes: int = 16
    eval_seed: int = 10_000

    def __post_init__(self) -> None:
        for name, low in (
            ("timesteps", 1),
            ("num_formations", 1),
            ("env_runners", 0),
            ("rollout_fragment_length", 1),
            ("minibatch_size", 1),
            ("num_epochs", 1),
            ("checkpoint_every", 0),
            ("eval_episodes", 0),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"RLlibConfig.{name} = {value!r} must be an integer >= {low}")
        for name in ("lr", "gamma", "gae_lambda", "clip_param"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not 0 < value <= 1:
                raise ValueError(f"RLlibConfig.{name} = {value!r} must be in (0, 1]")
        if not (isinstance(self.reward_scale, int | float) and 0 < self.reward_scale <= 1e3):
            raise ValueError(
                f"RLlibConfig.reward_scale = {self.reward_scale!r} must be in (0, 1e3]"
            )
        if not self.hidden or any(not isinstance(w, int) or w < 1 for w in self.hidden):
            raise ValueError(f"RLlibConfig.hidden = {self.hidden!r} must be positive widths")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RLlibConfig:
        valid = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - valid)
        if unknown:
            raise ValueError(f"RLlibConfig: unknown field(s) {unknown}; valid: {sorted(valid)}")
        return cls(**data)


VF_CLIP = 1e4
"""PPO's value-loss clip: effectively none (RLlib's default, 10, caps the loss of the returns
a broken formation's termination penalty gives, so the critic would not learn them)."""

RUNNER_CPUS = 1
"""CPUs Ray reserves for each remote env runner; its simulator uses as many threads."""

SAMPLE_TIMEOUT_S = 600.0
"""How long the driver waits for a runner's samples (RLlib's 60 s default returns empty
iterations while a runner on a busy 2-core machine is still loading its compiled kernels)."""

ENV_NAME = "formation_slots"
"""The env creator's name in Ray's registry."""


def slot_env(env_config: dict[str, Any]) -> Any:
    """The slot VectorEnv of ``num_formations`` formations of ``scenario`` (checked against
    RLlib's ``num_envs`` when given)."""
    from formation_env.slot_vector import make_slot_vector_env

    env = make_slot_vector_env(
        env_config["scenario"],
        int(env_config["num_formations"]),
        global_state=bool(env_config["global_state"]),
        **dict(env_config.get("env", {})),
    )
    wanted = env_config.get("num_envs", env.num_envs)
    if wanted != env.num_envs:
        raise ValueError(
            f"num_envs_per_env_runner = {wanted} != {env.num_envs} slots "
            f"({env.num_formations} formations × {env.followers} followers)"
        )
    return env


def make_env(env_config: dict[str, Any]) -> Any:
    """RLlib's env creator (called on every runner with ``num_envs`` added): the slot
    VectorEnv, its rewards multiplied by ``reward_scale``."""
    import numba
    import torch
    from gymnasium.wrappers.vector import TransformReward

    # A runner evaluates one small MLP per step; torch's intra-op threads would contend with
    # the simulator (and each other runner) for the cores, and cost more than they save.
    torch.set_num_threads(1)
    if getattr(env_config, "worker_index", 0) > 0:  # a remote runner: the CPU Ray gave it
        numba.set_num_threads(min(numba.config.NUMBA_NUM_THREADS, RUNNER_CPUS))
    scale = float(env_config.get("reward_scale", 1.0))
    env = slot_env(env_config)
    return env if scale == 1.0 else TransformReward(env, lambda rewards: rewards * scale)


def slot_layout(config: RLlibConfig) -> tuple[int, int, int]:
    """(followers F, own observation size n, slot observation size) of the training env.
    Also steps it once: the simulator's kernels then compile here, once, into numba's disk
    cache, rather than in every env runner at once (each of which would take a minute of CPU
    on a small machine, past RLlib's sample timeout)."""
    import numpy as np

    env = slot_env(
        {"scenario": config.scenario, "num_formations": 1,
         "global_state": config.centralised_critic, "env": config.env}
    )  # fmt: skip
    env.reset(seed=0)
    env.step(np.zeros((env.num_envs, 2)))
    return env.followers, env.local_size, int(env.single_observation_space.shape[0])


def ppo_config(config: RLlibConfig) -> Any:
    """The RLlib ``PPOConfig`` of ``config``."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    from train.rllib.module import FollowerPPOModule

    followers, local_size, _ = slot_layout(config)
    slots = config.num_formations * followers
    batch = slots * config.rollout_fragment_length * max(1, config.env_runners)
    env_config = {
        "scenario": config.scenario,
        "num_formations": config.num_formations,
        "global_state": config.centralised_critic,
        "env": dict(config.env),
        "reward_scale": config.reward_scale,
    }
    model_config = {
        "actor_inputs": local_size,
        "centralised_critic": config.centralised_critic,
        "hidden": list(config.hidden),
        "log_std_init": config.log_std_init,
    }
    register_env(ENV_NAME, make_env)  # in Ray's registry: every runner of the cluster reads it
    return (
        PPOConfig()
        # the slot env clips its actions to its [-1, 1] box itself: RLlib's per-slot
        # unsquash/clip pass (a Python call per slot and step) would only repeat it
        .environment(
            env=ENV_NAME, env_config=env_config, normalize_actions=False, clip_actions=False
        )
        .env_runners(
            num_env_runners=config.env_runners,
            num_envs_per_env_runner=slots,
            num_cpus_per_env_runner=RUNNER_CPUS,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=config.rollout_fragment_length,
            sample_timeout_s=SAMPLE_TIMEOUT_S,
        )
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=min(config.minibatch_size, batch),
            num_epochs=config.num_epochs,
            lr=config.lr,
            gamma=config.gamma,
            lambda_=config.gae_lambda,
            clip_param=config.clip_param,
            vf_clip_param=VF_CLIP,
        )
        .rl_module(
            rl_module_spec=RLModuleSpec(module_class=FollowerPPOModule, model_config=model_config)
        )  # fmt: skip
        .learners(num_learners=0)
        .debugging(seed=config.seed)
    )
