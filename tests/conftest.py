"""Shared fixtures: the Panda models are built once per test session (setup, not under test),
the two in-process runs of the whole paper scenario, side by side, and the whole paper scenario
over Zenoh, first and alone.

The Zenoh run (``teleteach demo``, 225 s of real time) starts as soon as the tests are collected,
and every other test waits for it to end: the demo is checked on a machine that runs nothing
else, as a user runs it. Tests beside it would fill both cores, and on a virtual machine whose
CPU quota is below two whole cores the host then stops the machine's processes for up to
100 ms at a time (real-time priority and niceness inside the machine cannot prevent it; see
docs/decisions.md, "The demo runs alone in the suite"). The in-process tests come next, the other
real-time tests (marked ``integration``) last.
"""

from __future__ import annotations

import multiprocessing as mp
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor, wait
from pathlib import Path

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


BACKGROUND_DEMO = "tests/test_paper_zenoh.py::test_teleteach_demo_learns_all_five_skills_over_zenoh"
_DEMO = pytest.StashKey[dict]()


def _real_time(item: pytest.Item) -> bool:
    return item.get_closest_marker("integration") is not None


def pytest_collection_modifyitems(session, config, items):
    """In-process tests first, then the real-time ones, the background demo's first."""
    items.sort(key=lambda it: (_real_time(it), it.nodeid != BACKGROUND_DEMO))


def pytest_collection_finish(session):
    if not any(item.nodeid == BACKGROUND_DEMO for item in session.items):
        return
    root = Path(tempfile.mkdtemp(prefix="teleteach-demo-"))
    out = root / "demo"
    stdout, stderr = (root / "stdout.txt").open("w"), (root / "stderr.txt").open("w")
    cmd = [sys.executable, "-m", "teleteach", "demo", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=stdout, stderr=stderr, text=True)
    session.config.stash[_DEMO] = {
        "proc": proc,
        "root": root,
        "out": out,
        "files": (stdout, stderr),
    }


def pytest_sessionfinish(session):
    demo = session.config.stash.get(_DEMO, None)
    if demo is None:
        return
    if demo["proc"].poll() is None:
        demo["proc"].kill()
    demo["proc"].wait()
    for f in demo["files"]:
        f.close()
    shutil.rmtree(demo["root"], ignore_errors=True)


def _wait_for_demo(config, timeout_s: float = 600.0) -> dict | None:
    demo = config.stash.get(_DEMO, None)
    if demo is not None and "returncode" not in demo:
        demo["returncode"] = demo["proc"].wait(timeout=timeout_s)
        for f in demo["files"]:
            f.flush()
    return demo


@pytest.fixture
def background_demo(request) -> dict:
    """The background ``teleteach demo`` once it has ended: ``returncode``, ``out`` (its
    ``--out``), ``stdout`` and ``stderr``."""
    demo = _wait_for_demo(request.config)
    if demo is None:
        pytest.fail("the background demo starts only when its test is collected")
    return {
        **demo,
        "stdout": (demo["root"] / "stdout.txt").read_text(),
        "stderr": (demo["root"] / "stderr.txt").read_text(),
    }


@pytest.fixture(autouse=True)
def _demo_runs_alone(request):
    """Every test starts only once the background demo has ended."""
    if request.node.nodeid != BACKGROUND_DEMO:
        _wait_for_demo(request.config)
