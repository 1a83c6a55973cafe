"""formation-env: leader-follower formation control of wheeled mobile robots with wheel slip.

The simulation core (params, dynamics, paths, geometry, scenarios, BatchSim, the measurement
and the step outcome) imports no RL library and nothing above it (tests/test_layering.py); the
environment faces import their dependencies lazily. With gymnasium installed, importing the
package registers ``formation_env/Follower-v0``.
"""

import os

# OpenMP's threads (numba's threading layer of the threaded kernel) spin while they wait for
# work by default; on a machine shared with other processes the spinning made a threaded
# control step 4-40x slower (docs/benchmarks.md, "Threads"). They wait passively unless the
# user chose otherwise (the variable is read when OpenMP loads).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from formation_env import cache_guard  # noqa: E402

cache_guard.run()  # before any compiled module loads: never run stale machine code

from formation_env.outcome import TERMINATION_NAMES
from formation_env.params import InnerLoopParams, RobotParams, SimParams, TractionParams
from formation_env.presets import available as available_scenarios
from formation_env.presets import get as get_scenario
from formation_env.scenario import (
    FollowerStart,
    Friction,
    FrictionPatch,
    IcePatches,
    Randomization,
    Scenario,
)
from formation_env.sim import BatchSim

__version__ = "0.2.0"


def _register() -> None:
    """``gymnasium.make("formation_env/Follower-v0", ...)`` (the env module loads lazily).
    Without gymnasium installed the core still imports (tests/test_layering.py)."""
    try:
        import gymnasium
    except ImportError:
        return
    if "formation_env/Follower-v0" not in gymnasium.registry:
        gymnasium.register(
            id="formation_env/Follower-v0", entry_point="formation_env.single:FollowerEnv"
        )


_register()

_LAZY = {
    "parallel_env": "formation_env.pettingzoo_env",
    "env": "formation_env.pettingzoo_env",
    "raw_env": "formation_env.pettingzoo_env",
    "make_vec_env": "formation_env.vector",
}


def __getattr__(name: str):
    """The RL faces import PettingZoo / SB3 only when asked for. (The PettingZoo module is
    ``pettingzoo_env``, not ``env``: a submodule named ``env`` would shadow the ``env()``
    function once imported.)"""
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'formation_env' has no attribute {name!r}")


__all__ = [
    "BatchSim",
    "env",
    "make_vec_env",
    "parallel_env",
    "raw_env",
    "FollowerStart",
    "Friction",
    "FrictionPatch",
    "InnerLoopParams",
    "IcePatches",
    "Randomization",
    "RobotParams",
    "Scenario",
    "SimParams",
    "TERMINATION_NAMES",
    "TractionParams",
    "available_scenarios",
    "get_scenario",
]
