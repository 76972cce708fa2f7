"""Shared fixtures: the Panda models are built once per test session (setup, not under test),
and the two in-process runs of the whole paper scenario, side by side."""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from common.dynamics import PandaDynamics
from common.panda import PandaConfig
from common.scenario import Scenario, default_scenario_path, load_scenario
from tests.paper_runs import paper_run


@pytest.fixture(scope="session")
def panda_cfg() -> PandaConfig:
    return PandaConfig()


@pytest.fixture(scope="session")
def dynamics(panda_cfg) -> PandaDynamics:
    return PandaDynamics(panda_cfg)


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario(default_scenario_path())


@pytest.fixture(scope="session")
def paper_runs(tmp_path_factory) -> dict:
    """``{"lan": (out, results), "impaired": (out, results)}``: the two 225 s runs, each about
    2.7 min, in two worker processes at once (nothing else runs meanwhile: the suite waits)."""
    outs = {name: tmp_path_factory.mktemp(f"paper-{name}") for name in ("lan", "impaired")}
    ctx = mp.get_context("spawn")  # a clean interpreter per worker (no forked MuJoCo state)
    with ProcessPoolExecutor(2, mp_context=ctx) as pool:
        futures = {name: pool.submit(paper_run, name, out) for name, out in outs.items()}
        return {name: (outs[name], f.result()) for name, f in futures.items()}


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
