"""Running stations: in real time (one per process, over Zenoh) or in lockstep (one process).

This is where stations meet the transport, the loop and the files: the stations themselves
know none of them.
"""

from __future__ import annotations

import contextlib
import gc
import json
import logging
import os
import signal
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from common.errors import StationError
from common.lockstep import run_lockstep
from common.loop import LoopConfig, LoopStats, RateLoop
from common.scenario import Scenario
from common.transport import InprocBus
from netem.model import Impairment
from netem.profile import NetemProfile

if TYPE_CHECKING:
    from common.dashboard import DashboardConfig
from student_station.config import StudentConfig
from student_station.learner import Skill
from student_station.skill_file import SkillLibrary
from student_station.station import StudentStation
from teacher_station.config import TeacherConfig
from teacher_station.station import TeacherStation

Station = StudentStation | TeacherStation
_log = logging.getLogger("teleteach.runtime")


@dataclass(frozen=True)
class RunLimits:
    duration_s: float  # teleoperation time, counted from when the peer first appears
    wait_peer_s: float = 60.0  # give up if the peer has not appeared by then

    def __post_init__(self) -> None:
        if not self.duration_s > 0.0:
            raise ValueError(f"duration must be > 0 s, got {self.duration_s}")
        if not self.wait_peer_s > 0.0:
            raise ValueError(f"wait_peer_s must be > 0 s, got {self.wait_peer_s}")


class StopFlag:
    """Set by SIGTERM/SIGINT so a station finishes its tick, writes its files and exits."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def install(self) -> None:
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: self._event.set())

    def __bool__(self) -> bool:
        return self._event.is_set()


@contextlib.contextmanager
def realtime_os(priority: int, low_latency: bool = False):
    """SCHED_FIFO for this thread (if ``priority`` > 0) and a zero CPU DMA latency request (with
    it, or alone if ``low_latency``), each if permitted.

    Yields what was granted: ``{"rt_priority": int, "cpu_dma_latency": bool}``.
    """
    granted = {"rt_priority": 0, "cpu_dma_latency": False}
    old_policy = os.sched_getscheduler(0)
    old_param = os.sched_getparam(0)
    latency = None
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            granted["rt_priority"] = priority
        except (PermissionError, OSError) as exc:
            _log.info(
                "real-time priority not granted (%s); running with the default scheduler", exc
            )
    if priority > 0 or low_latency:
        try:
            latency = open("/dev/cpu_dma_latency", "wb", buffering=0)  # noqa: SIM115
            latency.write(struct.pack("i", 0))
            granted["cpu_dma_latency"] = True
        except OSError:
            latency = None
    try:
        yield granted
    finally:
        if latency is not None:
            latency.close()
        if granted["rt_priority"]:
            os.sched_setscheduler(0, old_policy, old_param)


FINISHED_LINGER_S = 1.0


def run_realtime(
    station: Station, loop_cfg: LoopConfig, limits: RunLimits, stop: StopFlag | None = None
) -> dict:
    """Pace ``station`` in real time until ``limits.duration_s`` after its peer first appeared.

    The robot is controlled from the first tick (it holds its pose until the peer is there).
    Returns the loop figures of the measured part of the run.
    """
    loop = RateLoop(loop_cfg)
    state = {"t_start": None}

    def should_stop() -> bool:
        if stop:
            return True
        if state["t_start"] is None:
            if station.link.present:
                state["t_start"] = loop.sim_time_s
                loop.restart_stats()
            elif loop.sim_time_s > limits.wait_peer_s:
                raise StationError(
                    f"{station.role}: no {'student' if station.role == 'teacher' else 'teacher'}"
                    f" appeared within {limits.wait_peer_s:g} s (check --connect/--listen and"
                    " --session)"
                )
            return False
        if hasattr(station, "check"):
            station.check()  # a station that refuses its peer stops with the reason
        if getattr(station, "finished", False):  # a scenario that ends by itself (rolling)
            # ... a second on, so the peer hears that it is done
            state.setdefault("t_finished", loop.sim_time_s)
            return loop.sim_time_s - state["t_finished"] >= FINISHED_LINGER_S
        return loop.sim_time_s - state["t_start"] >= limits.duration_s

    # The tick allocates only small, acyclic temporaries that reference counting frees: the cycle
    # collector's pauses would only add jitter, so it is off while the loop runs.
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        with realtime_os(loop_cfg.rt_priority) as granted:
            loop.start()
            # the station's clock: wall time of each tick's deadline (the instant its state
            # belongs to), so stamps, delays and the liveliness timeout are on the peer's clock
            station.clock_origin = time.time() - station.sim_time()
            stats = loop.run(station, should_stop)
    finally:
        gc.enable()
        gc.unfreeze()
    summary = stats.summary()
    summary.update(granted)
    summary["peer_seen"] = state["t_start"] is not None
    return summary


def write_station_outputs(station: Station, loop_summary: dict, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    report = station.report()
    report["loop"] = loop_summary
    path = out_dir / f"{station.role}.json"
    path.write_text(json.dumps(report, indent=2, default=_json_default))
    station.trace.save(out_dir / f"{station.role}_trace.npz")
    return path


def _json_default(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def open_dashboard(
    cfg: DashboardConfig | None,
    session: str,
    role: str | None,
    dt: float,
    profile: str | None = None,
) -> tuple[object | None, dict]:
    """The dashboard worker process and a logger per station this process runs (``role``, or
    both if None); nothing when off. Started before the loop: the loggers only write to a
    pipe, the worker does the Rerun work (:mod:`common.dashboard_worker`). ``profile``: None
    for the periodic stations, ``"rolling"`` for P2's (:mod:`common.dashboard_rolling`)."""
    if cfg is None or not cfg.enabled:
        return None, {}
    from common.dashboard_worker import DashboardWorker

    worker = DashboardWorker(cfg, session, role, dt, profile=profile)
    if not worker.enabled:
        return None, {}
    return worker, worker.loggers


def close_dashboard(worker, loggers: dict) -> None:
    """Let the worker flush and finish (the .rrd is complete afterwards)."""
    if worker is None:
        return
    dropped = worker.dropped()
    if dropped:
        _log.warning("Rerun: %d dashboard frames dropped (the worker fell behind)", dropped)
    worker.close()


def incoming_impairment(profile: NetemProfile | None, role: str, seed: int) -> Impairment | None:
    """The impairment of the direction that arrives at ``role`` (None if it impairs nothing).

    Each direction draws from its own stream: the profile's seed (or ``seed``) and the direction.
    """
    if profile is None:
        return None
    cfg = profile.to_student if role == "student" else profile.to_teacher
    if cfg.is_null:
        return None
    base = cfg.seed if cfg.seed is not None else seed
    return Impairment(cfg, 2 * base + (0 if role == "student" else 1))


@dataclass
class InprocRun:
    teacher: TeacherStation
    student: StudentStation
    teacher_loop: dict
    student_loop: dict
    wall_s: float


def run_inproc(
    scenario: Scenario,
    teacher_cfg: TeacherConfig,
    student_cfg: StudentConfig,
    duration_s: float,
    on_tick=None,
    skill: Skill | None = None,
    library: SkillLibrary | None = None,
    netem: NetemProfile | None = None,
    net_seed: int = 0,
    dashboard: DashboardConfig | None = None,
    session: str = "inproc",
) -> InprocRun:
    """Both stations in lockstep over the in-memory bus, on simulated time.

    ``skill``: the student starts from it; ``library``: where the student's learned skills go;
    ``netem``: the impairment of each direction, seeded by ``net_seed`` (unless it has a seed);
    ``dashboard``: Rerun logging of both stations into one recording named ``session``.
    """
    bus = InprocBus()
    worker, loggers = open_dashboard(dashboard, session, None, teacher_cfg.scene.timestep_s)
    teacher = TeacherStation(
        teacher_cfg,
        scenario,
        bus.end("teacher"),
        impairment=incoming_impairment(netem, "teacher", net_seed),
        dashboard=loggers.get("teacher"),
    )
    student = StudentStation(
        student_cfg,
        bus.end("student"),
        skill=skill,
        on_autonomous=library.save if library is not None else None,
        impairment=incoming_impairment(netem, "student", net_seed),
        dashboard=loggers.get("student"),
    )
    if abs(teacher.dt - student.dt) > 1e-12:
        raise StationError(f"stations step at different rates: {teacher.dt} vs {student.dt} s")
    n = int(round(duration_s / student.dt))
    stats = [LoopStats(1.0 / teacher.dt), LoopStats(1.0 / student.dt)]
    t0 = time.perf_counter()
    try:
        run_lockstep([teacher, student], bus.flush, n, stats, on_tick)
        wall = time.perf_counter() - t0  # the run itself, not the dashboard's last flush
    finally:
        close_dashboard(worker, loggers)
    for st in stats:
        st.wall_s = wall
    if library is not None:
        library.flush()
    return InprocRun(teacher, student, stats[0].summary(), stats[1].summary(), wall)
