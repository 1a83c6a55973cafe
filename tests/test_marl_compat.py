"""The MARL engines' own wrappers run our envs as they are (the `marl` extra: TorchRL)."""

import numpy as np
import pytest

import formation_env

torchrl = pytest.importorskip(
    "torchrl", reason="TorchRL is not installed: pip install -e '.[marl]' (CI installs it)"
)
from torchrl.envs.libs.gym import GymEnv  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


@pytest.mark.parametrize("use_mask", [False, True])
def test_torchrl_wraps_the_parallel_env(use_mask):
    # random actions must not end the 200 steps: no broken-formation or collision termination
    never_ends = {"formation_broken_distance": None, "collision_radius": None, **FAST}
    env = PettingZooWrapper(
        formation_env.parallel_env("random", **never_ends), return_state=True, use_mask=use_mask
    )
    env.set_seed(0)
    check_env_specs(env)
    rollout = env.rollout(200)
    assert rollout.batch_size[0] == 200
    info = rollout["next", "follower", "info"]
    assert set(info.keys()) >= {"procrustes", "termination", "reward_procrustes"}
    assert rollout["next", "state"].shape == (200, 3 * 8)  # 3 robots × the slip plant's 8 states


def test_torchrl_wraps_the_aec_env():
    never_ends = {"formation_broken_distance": None, "collision_radius": None, **FAST}
    env = PettingZooWrapper(
        formation_env.env("paper_b_mu07", **never_ends), return_state=True, use_mask=True
    )
    env.set_seed(0)
    check_env_specs(env)
    assert env.rollout(100).batch_size[0] == 100


def test_torchrl_gym_env_makes_the_follower_env():
    env = GymEnv(
        "formation_env/Follower-v0", scenario="paper_b_mu07", formation_broken_distance=None,
        collision_radius=None, **FAST,
    )  # fmt: skip
    env.set_seed(0)
    check_env_specs(env)
    rollout = env.rollout(50)
    assert rollout["next", "observation"].shape == (50, 19)
    assert np.isfinite(rollout["next", "reward"].numpy()).all()


def test_render_accepts_the_mode_rllib_passes():
    env = formation_env.parallel_env("paper_b_mu07", render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render("rgb_array").ndim == 3
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        env.render("human")
