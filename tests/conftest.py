"""Shared fixtures: the Panda models are built once per test session (setup, not under test),
and the two in-process runs of the whole paper scenario, side by side."""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor, wait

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
def paper_runs(tmp_path_factory):
    """``paper_runs(name) -> (out, results)`` for ``"lan"`` and ``"impaired"``: the two 225 s
    runs, each about 2.7 min, started in two worker processes at once when first asked for.
    Asking for one waits for both to end (so neither runs on behind the real-time tests),
    then gives that one's results: one run failing fails only its own tests."""
    outs = {name: tmp_path_factory.mktemp(f"paper-{name}") for name in ("lan", "impaired")}
    ctx = mp.get_context("spawn")  # a clean interpreter per worker (no forked MuJoCo state)
    with ProcessPoolExecutor(2, mp_context=ctx) as pool:
        futures = {name: pool.submit(paper_run, name, out) for name, out in outs.items()}

        def get(name: str) -> tuple:
            wait(futures.values())
            return outs[name], futures[name].result()

        yield get


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
