import numpy as np
import pytest

from formation_env.params import RobotParams, TractionParams


@pytest.fixture
def robot() -> RobotParams:
    return RobotParams()


@pytest.fixture
def traction() -> TractionParams:
    return TractionParams()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
