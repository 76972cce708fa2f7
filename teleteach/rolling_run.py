"""A rolling scenario run end to end: both stations, in process (lockstep) or over Zenoh.

The run ends when the student has done every phase (or at ``max_s`` of simulated time). Its
``results.json`` carries the ``rolling`` section: each phase's figures and verdict, the skill
library, the Kalman filter's noise figures; and the run's safety and network counts.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from common.lockstep import run_lockstep
from common.loop import LoopStats
from common.rolling_spec import Control, RollingScenario
from common.transport import InprocBus
from netem.profile import NetemProfile
from student_station.rolling.config import RollingStudentConfig
from student_station.rolling.station import RollingStudentStation
from teacher_station.config import TeacherConfig
from teacher_station.rolling.station import RollingTeacherStation
from teleteach.runtime import close_dashboard, incoming_impairment, open_dashboard

if TYPE_CHECKING:
    from common.dashboard import DashboardConfig

ROLL = 3
DASHBOARD_PROFILE = "rolling"  # common.dashboard_rolling.PROFILE (not imported: it loads rerun)


def kalman_figures(trace: dict) -> dict:
    """The sensor's noise and what the filter leaves of it, over the ROLL stages of the
    autonomous phases (a steady force reference): std of (raw − true) and (filtered − true)
    along z, the true force being the sensed one without the sensor's noise."""
    roll = (trace["stage"] == ROLL) & np.isin(trace["phase"], trace.get("autonomous", ()))
    if not roll.any():
        return {"noise_raw_n": None, "noise_filtered_n": None, "reduction": None}
    true = trace["f_true"][roll, 2]
    raw = float(np.std(trace["f_raw"][roll, 2] - true))
    filtered = float(np.std(trace["f_kf"][roll, 2] - true))
    return {"noise_raw_n": raw, "noise_filtered_n": filtered, "reduction": raw / filtered}


def rolling_results(scn: RollingScenario, teacher: dict, student: dict, trace: dict, **extra):
    """results.json of a rolling run from the stations' reports and the student's trace."""
    phases = student["phases"]
    passed = [p["expect"]["passed"] for p in phases]
    auto = [i for i, p in enumerate(scn.phases) if p.control == Control.AUTONOMOUS]
    return {
        "scenario": scn.name,
        **extra,
        "rolling": {
            "scenario": scn.name,
            "phases": phases,
            "passed": bool(passed) and all(passed) and len(phases) == len(scn.phases),
            "library": sorted(student["library"].values()),
            "kalman": kalman_figures({**trace, "autonomous": auto}),
            "operator": teacher["operator"],
        },
        "safety": {"student": student["safety"], "teacher": teacher["safety"]},
        "network": {"student": student["network"], "teacher": teacher["network"]},
        "refused": student["refused"],
    }


def run_rolling_inproc(
    scn: RollingScenario,
    teacher_cfg: TeacherConfig,
    student_cfg: RollingStudentConfig,
    netem: NetemProfile | None = None,
    net_seed: int = 0,
    max_s: float = 400.0,
    dashboard: DashboardConfig | None = None,
    session: str = "inproc",
) -> tuple[RollingTeacherStation, RollingStudentStation, dict]:
    """Both rolling stations in lockstep over the in-memory bus until the scenario is done.
    ``dashboard``: Rerun logging of both into one recording named ``session``."""
    bus = InprocBus()
    dt = teacher_cfg.scene.timestep_s
    worker, loggers = open_dashboard(dashboard, session, None, dt, DASHBOARD_PROFILE)
    try:
        teacher = RollingTeacherStation(
            teacher_cfg, scn, bus.end("teacher"),
            impairment=incoming_impairment(netem, "teacher", net_seed),
            dashboard=loggers.get("teacher"),
        )  # fmt: skip
        student = RollingStudentStation(
            student_cfg, scn, bus.end("student"),
            impairment=incoming_impairment(netem, "student", net_seed),
            dashboard=loggers.get("student"),
        )  # fmt: skip
        stats = [LoopStats(1.0 / teacher.dt), LoopStats(1.0 / student.dt)]
        chunk = 1000
        t0 = time.perf_counter()
        while not (student.finished and teacher.finished) and student.sim_time() < max_s:
            run_lockstep([teacher, student], bus.flush, chunk, stats)
            student.check()
        wall = time.perf_counter() - t0  # the run itself, not the dashboard's last flush
    finally:
        close_dashboard(worker, loggers)
    return teacher, student, {"wall_s": wall, "sim_s": student.sim_time()}


def write_rolling(out: Path, results: dict, teacher, student) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    path.write_text(json.dumps(results, indent=2, default=_plain))
    student.trace.save(out / "student_trace.npz")
    teacher.trace.save(out / "teacher_trace.npz")
    return path


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
