"""Shared fixtures: the Panda models are built once per test session (setup, not under test)."""

from __future__ import annotations

import numpy as np
import pytest

from common.dynamics import PandaDynamics
from common.panda import PandaConfig
from common.scenario import Scenario, default_scenario_path, load_scenario


@pytest.fixture(scope="session")
def panda_cfg() -> PandaConfig:
    return PandaConfig()


@pytest.fixture(scope="session")
def dynamics(panda_cfg) -> PandaDynamics:
    return PandaDynamics(panda_cfg)


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario(default_scenario_path())


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
