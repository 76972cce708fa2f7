"""Two real station processes over Zenoh on loopback (the CLI, real sessions, real sockets)."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from common.netutil import free_tcp_port, loopback_endpoint
from common.scenario import default_scenario_path, load_scenario
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.demo import station_command
from teleteach.runtime import run_inproc

pytestmark = pytest.mark.integration

DURATION_S = 10.0  # the first 10 s of the paper scenario are skill S1


class Proc:
    """A station process whose stderr lines are collected by a thread (no sleeps to sync)."""

    def __init__(self, role, session, endpoint, duration, out):
        # plain bilateral teleoperation (η pinned at 0, no learner), as in the in-process twin
        sets = ["eta=0.0", "learn=false"] if role == "student" else []
        cmd = station_command(role, session, endpoint, duration, out, sets=sets)
        self.p = subprocess.Popen(
            cmd,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.log: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stderr:
            self.lines.put(line)

    def wait_for(self, text: str, timeout: float) -> float:
        """Block until a stderr line contains ``text``; returns the time it was seen."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.05)
            except queue.Empty:
                if self.p.poll() is not None and self.lines.empty():
                    break
                continue
            self.log.append(line)
            if text in line:
                return time.time()
        raise AssertionError(f"{text!r} not seen within {timeout} s; log: {''.join(self.log)}")

    def finish(self, timeout: float) -> int:
        code = self.p.wait(timeout=timeout)
        while not self.lines.empty():
            self.log.append(self.lines.get())
        assert code == 0, "".join(self.log)
        return code


def session_name() -> str:
    return f"test-{uuid.uuid4().hex[:10]}"


@pytest.fixture(scope="module")
def zenoh_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("zenoh_s1")
    endpoint, session = loopback_endpoint(free_tcp_port()), session_name()
    student = Proc("student", session, endpoint, DURATION_S, out)
    teacher = Proc("teacher", session, endpoint, DURATION_S, out)
    teacher.finish(timeout=90)
    student.finish(timeout=30)
    return {r: json.loads((out / f"{r}.json").read_text()) for r in ("student", "teacher")}


def test_student_follows_teacher_over_zenoh(zenoh_run):
    tele = zenoh_run["student"]["teleop"]
    # over every tick, including any the VM stalled (the required bounds) ...
    assert tele["xy_rmse_all_m"] <= 5e-3
    assert tele["force_rmse_all_n"] <= 2.0
    # ... and the controller's own figure, on undisturbed ticks, which nearly every tick is
    assert tele["xy_rmse_m"] <= 5e-3 and tele["force_rmse_n"] <= 2.0
    assert tele["disturbed_fraction"] < 0.2
    for role in ("student", "teacher"):
        net = zenoh_run[role]["network"]
        assert net["rejected"] == 0
        assert net["accepted"] > 0.95 * DURATION_S * 1000


@pytest.mark.parametrize("role", ["student", "teacher"])
def test_each_station_keeps_its_rate(zenoh_run, role):
    loop = zenoh_run[role]["loop"]
    expected = DURATION_S * loop["rate_hz"]
    assert abs(loop["ticks"] - expected) <= 0.005 * expected
    # the world kept pace with the wall clock over the measured run
    assert abs(loop["ticks"] - loop["wall_s"] * loop["rate_hz"]) <= 0.005 * expected
    assert loop["on_time_fraction"] >= 0.95
    # catch-up policy: beyond 10 ms of lag the missed control ticks are skipped (counted) and the
    # world coasts through them, so simulated time never trails wall time by more than ~10 ms
    # plus one tick once the process runs; a stall of the VM itself (tens of ms at times) is
    # reported as max_stall_ms, not hidden
    assert loop["max_lag_ms"] <= 20.0
    assert loop["max_stall_ms"] >= loop["max_lag_ms"]


def test_inproc_and_zenoh_give_the_same_tracking_figures(zenoh_run):
    """The controller's tracking on undisturbed ticks (a VM stall of a process, which lockstep
    never has, is reported apart: disturbed fraction and all-ticks figures)."""
    scenario = load_scenario(default_scenario_path())
    inproc = run_inproc(scenario, TeacherConfig(), StudentConfig(eta=0.0, learn=False), DURATION_S)
    a, b = inproc.student.report()["teleop"], zenoh_run["student"]["teleop"]
    assert b["force_rmse_n"] == pytest.approx(a["force_rmse_n"], rel=0.20)
    # x-y: 20%, or the timing noise real time adds to a 0.085 mm figure: 0.088-0.154 mm measured
    # over Zenoh on this VM (the SR moves 0.1 mm in half a tick at 0.2 m/s)
    assert b["xy_rmse_m"] == pytest.approx(a["xy_rmse_m"], rel=0.20, abs=1e-4)


def test_killed_teacher_is_detected_the_student_holds_then_resumes(tmp_path):
    endpoint, session = loopback_endpoint(free_tcp_port()), session_name()
    out_s, out_t1, out_t2 = tmp_path / "s", tmp_path / "t1", tmp_path / "t2"
    student = Proc("student", session, endpoint, 60.0, out_s)
    teacher = Proc("teacher", session, endpoint, 60.0, out_t1)
    student.wait_for("teacher present", timeout=60)
    time.sleep(3.0)  # let it teleoperate (this is the scenario, not a synchronisation)
    teacher.p.send_signal(signal.SIGKILL)
    t_kill = time.time()
    teacher.p.wait(timeout=10)
    student.wait_for("teacher lost", timeout=5)
    time.sleep(2.5)
    teacher2 = Proc("teacher", session, endpoint, 5.0, out_t2)
    student.wait_for("teacher present", timeout=60)
    teacher2.finish(timeout=60)
    student.wait_for("teacher lost", timeout=5)
    student.p.send_signal(signal.SIGTERM)  # a station stops cleanly and writes its files
    student.finish(timeout=30)

    report = json.loads((out_s / "student.json").read_text())
    events = report["network"]["events"]
    assert [e["event"] for e in events] == ["present", "lost", "present", "lost"]
    t_lost = events[1]["t"]
    # detected within 150 ms (the station clock is its tick's deadline, which trails wall time by
    # at most the 10 ms catch-up bound plus a tick: hence the lower bound)
    assert -0.011 < t_lost - t_kill <= 0.150
    trace = np.load(out_s / "student_trace.npz")
    t, x = trace["t_clock"], trace["x"]
    hold = (t >= t_lost) & (t <= t_lost + 2.0)
    assert hold.sum() > 150
    assert np.linalg.norm(x[hold] - x[hold][0], axis=1).max() < 5e-3  # holds still
    t_back, t_gone = events[2]["t"], events[3]["t"]
    resumed = (t >= t_back + 2.0) & (t < t_gone - 0.2)
    err = np.linalg.norm(x[resumed, :2] - trace["x_t"][resumed, :2], axis=1)
    assert resumed.sum() > 150
    assert np.sqrt(np.mean(err**2)) < 5e-3  # teleoperation resumed, no restart of the student
    print(
        f"detected {1e3 * (t_lost - t_kill):.1f} ms after the kill; drift "
        f"{1e3 * np.linalg.norm(x[hold] - x[hold][0], axis=1).max():.2f} mm; resumed x-y RMSE "
        f"{1e3 * np.sqrt(np.mean(err**2)):.2f} mm"
    )
    assert Path(out_t2 / "teacher.json").exists()
