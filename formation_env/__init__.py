"""formation-env: leader-follower formation control of wheeled mobile robots with wheel slip.

The simulation core (params, dynamics, paths, geometry, scenarios, BatchSim) is importable
without any RL library; the environment faces import their dependencies lazily.
"""

from formation_env.params import InnerLoopParams, RobotParams, SimParams, TractionParams
from formation_env.presets import available as available_scenarios
from formation_env.presets import get as get_scenario
from formation_env.scenario import FollowerStart, Friction, FrictionPatch, Randomization, Scenario
from formation_env.sim import BatchSim

__version__ = "0.1.0"

__all__ = [
    "BatchSim",
    "FollowerStart",
    "Friction",
    "FrictionPatch",
    "InnerLoopParams",
    "Randomization",
    "RobotParams",
    "Scenario",
    "SimParams",
    "TractionParams",
    "available_scenarios",
    "get_scenario",
]
