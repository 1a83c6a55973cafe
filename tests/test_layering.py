"""The core imports one way: no RL library, no controllers, no training code (DESIGN)."""

import subprocess
import sys
import textwrap

BLOCKED = ("gymnasium", "pettingzoo", "stable_baselines3", "torch", "baselines", "agents", "train")
CORE = (
    "formation_env.params", "formation_env.dynamics", "formation_env.paths",
    "formation_env.geometry", "formation_env.geometry_compiled", "formation_env.scenario",
    "formation_env.presets", "formation_env.sim", "formation_env.measure",
    "formation_env.observation_spec", "formation_env.observe", "formation_env.outcome",
    "formation_env.estimation", "formation_env.controller_model",
    "formation_env.reward",
)  # fmt: skip


def test_core_imports_and_steps_with_the_upper_layers_blocked():
    script = textwrap.dedent(
        f"""
        import importlib, importlib.abc, sys
        BLOCKED = {BLOCKED!r}

        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in BLOCKED:
                    raise ImportError(f"blocked: {{name}}")
                return None

        sys.meta_path.insert(0, Block())
        for module in {CORE!r}:
            importlib.import_module(module)
        import numpy as np
        from formation_env.observe import follower_observations, formation_view
        from formation_env.observation_spec import block
        from formation_env.presets import get
        from formation_env.sim import BatchSim

        sim = BatchSim(get("paper_b_mu07"), batch_size=2, seed=0)
        sim.step(np.zeros((2, 3, 2)))
        assert follower_observations(formation_view(sim)).shape == (2, 2, len(block(None)))
        assert sim.shape_distortion().shape == (2,)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
        assert not loaded, loaded
        print("ok")
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"
