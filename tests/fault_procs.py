"""Station, router and proxy processes for the fault tests (tests/test_faults.py), and what
their reports say about a fault."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from common.netutil import free_tcp_port, loopback_endpoint
from tests.tcp_proxy import TcpProxy
from tests.test_zenoh_stations import Proc, session_name

# One skill, S1's circle: demonstrated for ``demo`` s, then hands off (the operator lets go).
SCENARIO = """
name = "faults"
center = [0.45, 0.0]
[operator]
stiffness = 600.0
damping = 40.0
[[skill]]
name = "S1"
omega = 2.4
demo = {demo}
hands_off = 60.0
x  = {{ mean = 0.0,   cos = [0.08], sin = [0.0] }}
y  = {{ mean = 0.0,   cos = [0.0],  sin = [-0.08] }}
fz = {{ mean = -12.0, cos = [6.0],  sin = [0.0] }}
"""


class Station(Proc):
    """A process started from an explicit command line (stderr collected as in Proc)."""

    def __init__(self, cmd: list[str]) -> None:  # Proc's reader, wait_for and finish
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.p = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env
        )
        self.lines = queue.Queue()
        self.log = []
        threading.Thread(target=self._read, daemon=True).start()

    def stop(self, timeout: float = 30.0) -> None:
        """SIGTERM: the station finishes its tick, writes its files and exits 0."""
        self.p.send_signal(signal.SIGTERM)
        self.finish(timeout)


def station(role: str, args: list[str]) -> Station:
    return Station([sys.executable, "-m", "teleteach", role, *args])


def kill_all(*procs) -> None:
    for proc in procs:
        if proc is not None and proc.p.poll() is None:
            proc.p.send_signal(signal.SIGCONT)
            proc.p.kill()
            proc.p.wait(timeout=10)


def station_args(session: str, out: Path, flag: str, endpoint: str, *extra: str) -> list[str]:
    return ["--session", session, flag, endpoint, "--out", str(out), "--duration", "60", *extra]


def load(out: Path, role: str) -> tuple[dict, dict]:
    report = json.loads((out / f"{role}.json").read_text())
    trace = dict(np.load(out / f"{role}_trace.npz"))
    return report, trace


def events(report: dict) -> list[tuple[str, float]]:
    return [(e["event"], e["t"]) for e in report["network"]["events"]]


def around(ev: list[tuple[str, float]], t_fault: float) -> tuple[float, float]:
    """The first loss at or after ``t_fault`` (less the station clock's 11 ms lag behind wall
    time) and the presence after it (a loaded VM may flap the link once before a fault)."""
    i = next((k for k, (e, t) in enumerate(ev) if e == "lost" and t > t_fault - 0.011), None)
    assert i is not None and i + 1 < len(ev), f"no loss and return after the fault: {ev}"
    assert ev[i + 1][0] == "present", ev
    return ev[i][1], ev[i + 1][1]


def rmse_xy(trace: dict, t0: float, t1: float) -> float:
    t = trace["t_clock"]
    sel = (t >= t0) & (t < t1)
    assert sel.sum() >= 50, f"only {sel.sum()} trace rows in [{t0}, {t1})"
    err = np.linalg.norm(trace["x"][sel, :2] - trace["x_t"][sel, :2], axis=1)
    return float(np.sqrt(np.mean(err**2)))


def pair_through_proxy(tmp_path, scenario, student_sets=()):
    port, session = free_tcp_port(), session_name()
    proxy = TcpProxy(port)
    out_s, out_t = tmp_path / "s", tmp_path / "t"
    sets = [a for s in student_sets for a in ("--set", s)]
    student = station(
        "student", station_args(session, out_s, "--listen", loopback_endpoint(port), *sets)
    )
    teacher = station(
        "teacher",
        station_args(session, out_t, "--connect", proxy.endpoint, "--scenario", str(scenario)),
    )
    return proxy, student, teacher, out_s, out_t


def router(endpoint: str, light: bool = False) -> Station:
    """``teleteach router``, or with ``light`` the same command as ``python -m
    teleteach.cli_link`` (without the stations' imports: up in about a second, not several)."""
    module = ["teleteach.cli_link"] if light else ["teleteach", "router"]
    return Station([sys.executable, "-m", *module, "--listen", endpoint])
