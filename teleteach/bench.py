"""``teleteach bench``: the benchmarks of SPEC §13, every figure from one run on one machine.

Ratios (project against a baseline measured in the same run) are what carry across machines.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

from common.loop import LoopConfig, RateLoop
from common.messages import MessageLimits, Receiver, TeacherState, encode
from common.netutil import free_tcp_port, loopback_endpoint
from common.panda import PandaConfig
from common.robot import Robot
from common.scenario import Scenario
from common.sim import SceneConfig
from common.task_control import PostureConfig
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.demo import station_command
from teleteach.runtime import realtime_os, run_inproc


def _stats(samples_us) -> dict:
    x = np.asarray(samples_us, dtype=float)
    return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99))}


def floor_us(n: int = 5000) -> dict:
    """One MuJoCo step with the sponge pressed on the table plus the Pinocchio terms."""
    robot = Robot(PandaConfig(), SceneConfig(table=True), PostureConfig(), (0.45, 0.0, 0.205))
    for _ in range(1000):  # press onto the table first
        robot.sense()
        robot.command(np.array([0.0, 0.0, -12.0]) - 60.0 * robot.xd)
        robot.step()
    sim, dyn = robot.sim, robot.dyn
    out = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        t0 = clock()
        sim.read(robot.q, robot.dq, robot.tau_contact)
        dyn.update(robot.q, robot.dq)
        sim.step(robot.tau)
        out[i] = clock() - t0
    return _stats(1e6 * out)


def stations_inproc(scenario: Scenario, seconds: float) -> dict:
    run = run_inproc(scenario, TeacherConfig(), StudentConfig(), seconds)
    tick = {
        "teacher": {
            "median": 1e3 * run.teacher_loop["median_tick_ms"],
            "p99": 1e3 * run.teacher_loop["p99_tick_ms"],
        },
        "student": {
            "median": 1e3 * run.student_loop["median_tick_ms"],
            "p99": 1e3 * run.student_loop["p99_tick_ms"],
        },
    }
    sections = {r: getattr(run, r).report()["sections_us"] for r in ("teacher", "student")}
    breakdown = {
        name: sections["student"][name]["median"] + sections["teacher"][name]["median"]
        for name in sections["student"]
    }
    return {
        "station_tick_us": tick,
        "breakdown_us": breakdown,  # both stations' medians added: one round of the pair
        "breakdown_by_station_us": sections,
        "inproc_realtime_factor": seconds / run.wall_s,
    }


def rtt(n: int = 2000) -> dict:
    """Round trip of the project's message path (encode → Zenoh → echo → decode + validate)
    against a bare Zenoh ping-pong of the same payload size, same QoS, same run."""
    from teleteach.zenoh_echo import measure_rtt

    limits = MessageLimits(max_age_s=None)
    receiver = Receiver("teacher", limits)
    x = np.array([0.45, 0.01, 0.2])

    seq = itertools.count()

    def make(_: int) -> bytes:  # a fresh, valid message each round trip
        return encode(TeacherState(next(seq), time.time(), x, x, x))

    payload = make(0)
    bare, project = [], []
    # Interleaved chunks, with the CPUs kept out of deep idle states as the stations keep them,
    # so that neither path is measured on a colder machine than the other.
    with realtime_os(0, low_latency=True):
        for _ in range(4):
            bare.append(measure_rtt(loopback_endpoint(free_tcp_port()), payload, n // 4, 100))
            project.append(
                measure_rtt(
                    loopback_endpoint(free_tcp_port()),
                    payload,
                    n // 4,
                    100,
                    encode=make,
                    decode=lambda b: receiver.accept(b, time.time()),
                )
            )
    p, b = _stats(np.concatenate(project)), _stats(np.concatenate(bare))
    if receiver.rejected or receiver.accepted < n:
        raise RuntimeError(f"RTT bench: the project path rejected messages: {receiver.stats()}")
    return {
        "project": p,
        "bare_zenoh": b,
        "ratio": p["median"] / b["median"],
        "payload_bytes": len(payload),
    }


class _Idle:
    def tick(self) -> None:
        pass

    def coast(self, n: int) -> None:
        pass


def bare_loop_misses(seconds: float) -> float:
    """Fraction of late ticks of a no-work 1 kHz loop (run in a child process by the bench)."""
    loop = RateLoop(LoopConfig())
    loop.start()
    end = loop.clock() + seconds
    with realtime_os(LoopConfig().rt_priority):
        stats = loop.run(_Idle(), lambda: loop.clock() >= end)
    return stats.overruns / max(stats.control_ticks, 1)


def deadline_misses(scenario_path, seconds: float) -> dict:
    """Late-tick fraction of the two stations over Zenoh against a pair of bare 1 kHz loops
    (two processes doing no work), measured one after the other in the same run."""
    code = f"from teleteach.bench import bare_loop_misses; print(bare_loop_misses({seconds}))"
    pair = [
        subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    bare = [float(p.communicate()[0].strip().splitlines()[-1]) for p in pair]
    with tempfile.TemporaryDirectory() as tmp:
        endpoint, session = loopback_endpoint(free_tcp_port()), f"bench-{uuid.uuid4().hex[:8]}"
        procs = [
            subprocess.Popen(
                station_command(
                    role,
                    session,
                    endpoint,
                    seconds,
                    Path(tmp),
                    scenario_path if role == "teacher" else None,
                ),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for role in ("student", "teacher")
        ]
        for p in procs:
            p.wait(timeout=120 + seconds)
        loops = [
            json.loads((Path(tmp) / f"{r}.json").read_text())["loop"]
            for r in ("student", "teacher")
        ]
    late = sum(lp["overruns"] + lp["skipped"] for lp in loops)
    return {
        "project": late / sum(lp["ticks"] for lp in loops),
        "bare_loop": float(np.mean(bare)),
        "station_loops": loops,
    }


def paper_scenario(scenario: Scenario, seconds: float | None) -> dict:
    """The scenario run to its end in process with every part on (learner, autonomy law,
    force control, tank): wall time against simulated time, each station's full tick."""
    duration = scenario.duration_s if seconds is None else min(seconds, scenario.duration_s)
    run = run_inproc(scenario, TeacherConfig(), StudentConfig(), duration)
    return {
        "scenario": scenario.name,
        "sim_s": duration,
        "wall_s": run.wall_s,
        "realtime_factor": duration / run.wall_s,
        "tick_us": {
            role: {
                "median": 1e3 * loop["median_tick_ms"],
                "p99": 1e3 * loop["p99_tick_ms"],
            }
            for role, loop in (("teacher", run.teacher_loop), ("student", run.student_loop))
        },
    }


def dashboard_tick_ratio(scenario: Scenario, seconds: float) -> dict:
    """Both stations in process with Rerun logging to a file (the default rates) against none:
    the mean tick cost of each, and the ratio on / off (SPEC §13 ``dashboard_tick_ratio``)."""
    from common.dashboard import parse_mode

    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, mode in (("off", "off"), ("on", f"save:{Path(tmp) / 'bench.rrd'}")):
            run = run_inproc(
                scenario,
                TeacherConfig(),
                StudentConfig(),
                seconds,
                dashboard=parse_mode(mode),
                session="bench",
            )
            n = run.student_loop["ticks"]
            figures[name] = 1e6 * run.wall_s / n  # both stations' ticks and the bus, per round
    return {
        "off_us": figures["off"],
        "on_us": figures["on"],
        "ratio": figures["on"] / figures["off"],
    }


def netem_us_per_message(n: int = 20_000) -> dict:
    """The impairment layer's cost (offer + release) per message of a 1 kHz stream of real
    payloads, with delay, jitter and burst loss, against decoding the same payloads."""
    from netem.model import Impairment
    from netem.spec import parse_spec

    limits = MessageLimits(max_age_s=None)
    payloads = [
        encode(TeacherState(i, 1e-3 * i, np.full(3, 0.4), np.zeros(3), np.zeros(3)))
        for i in range(n)
    ]
    imp = Impairment(parse_spec("delay=50ms,jitter=10ms,loss=5%,burst=3"), 0)
    clock = time.perf_counter
    t0 = clock()
    for i, p in enumerate(payloads):
        imp.offer(p, 1e-3 * i)
        imp.release(1e-3 * i)
    layer = clock() - t0
    receiver = Receiver("teacher", limits)
    t0 = clock()
    for i, p in enumerate(payloads):
        receiver.accept(p, 1e-3 * i)
    validate = clock() - t0
    return {
        "impairment": 1e6 * layer / n,
        "decode_validate": 1e6 * validate / n,
        "ratio": layer / validate,
    }


def tdpa_us_per_message(n: int = 20_000) -> float:
    """Both ends' TDPA (observer and controller) per tick, i.e. per message each way (µs)."""
    from common.passivity import StudentPassivity, TdpaConfig, TeacherPassivity

    cfg = TdpaConfig(enabled=True)
    teacher, student = TeacherPassivity(cfg), StudentPassivity(cfg)
    rng = np.random.default_rng(0)
    v = 0.05 * rng.normal(size=(n, 3))
    f = np.array([0.0, 0.0, -12.0]) + rng.normal(size=(n, 3))
    clock = time.perf_counter
    t0 = clock()
    for i in range(n):
        teacher.step(-f[i], f[i], v[i], student.port.e_in, 1e-3)
        student.step(v[i], f[i], f[i], v[i], 1.0, teacher.port.e_in, teacher.e_in_force, 1e-3)
    return 1e6 * (clock() - t0) / n


def sweep_throughput(scenario: Scenario, scenario_path, seconds: float) -> dict:
    """A small sweep (two profiles × TDPA on/off) in process: simulated seconds per wall second
    with one run per core, against the same runs one at a time in this process (the pool's
    start-up, a fresh interpreter importing MuJoCo and Pinocchio per worker, is included)."""
    import os

    from rich.console import Console

    from teleteach.experiment import run_experiment, sweep

    runs = sweep(["delay=20ms", "delay=50ms,loss=5%"], "both", 1)
    quiet = Console(quiet=True)
    jobs = os.cpu_count() or 1
    figures = {}
    for name, n_jobs in (("serial", 1), ("parallel", jobs)):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_experiment(
                scenario_path,
                scenario,
                "inproc",
                runs,
                Path(tmp),
                None,
                TeacherConfig(),
                StudentConfig(),
                [],
                [],
                quiet,
                seconds,
                n_jobs,
            )
            figures[name] = len(runs) * seconds / (time.perf_counter() - t0)
    return {
        "runs": len(runs),
        "sim_s_per_run": seconds,
        "jobs": jobs,
        "sim_s_per_wall_s": figures["parallel"],
        "serial_sim_s_per_wall_s": figures["serial"],
        "speedup": figures["parallel"] / figures["serial"],
    }


def run_bench(scenario: Scenario, scenario_path, quick: bool = False, progress=None) -> dict:
    """Every benchmark, in one process run. ``quick`` shortens each (for tests)."""
    from teleteach.bench_learner import learner_quality, learner_tick_us

    steps = [
        ("floor_us", lambda: floor_us(1000 if quick else 5000)),
        ("learner_tick_us", lambda: learner_tick_us(1.0 if quick else 10.0)),
        ("learner_quality", lambda: learner_quality(periods=4 if quick else 10)),
        ("stations", lambda: stations_inproc(scenario, 1.0 if quick else 10.0)),
        ("rtt_us", lambda: rtt(200 if quick else 2000)),
        ("deadline_misses", lambda: deadline_misses(scenario_path, 2.0 if quick else 10.0)),
        ("paper_scenario", lambda: paper_scenario(scenario, 2.0 if quick else None)),
        ("dashboard", lambda: dashboard_tick_ratio(scenario, 1.0 if quick else 10.0)),
        ("netem", lambda: netem_us_per_message(2000 if quick else 20_000)),
        ("tdpa_us_per_message", lambda: tdpa_us_per_message(2000 if quick else 20_000)),
        ("sweep", lambda: sweep_throughput(scenario, scenario_path, 1.0 if quick else 30.0)),
    ]
    out: dict = {}
    for name, fn in steps:
        if progress is not None:
            progress(name)
        value = fn()
        if name == "stations":
            out.update(value)
        elif name == "dashboard":
            out["dashboard_tick_ratio"] = value["ratio"]
            out["dashboard_tick_us"] = value
        elif name == "netem":
            out["netem_us_per_message"] = value["impairment"]
            out["netem_vs_decode"] = value
        else:
            out[name] = value
    return out
