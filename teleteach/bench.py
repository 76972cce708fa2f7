"""``teleteach bench``: the benchmarks, every figure from one run on one machine
(docs/performance.md).

Ratios (project against a baseline measured in the same run) are what carry across machines.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from common.messages import MessageLimits, TeacherState, encode
from common.panda import PandaConfig
from common.receiver import Receiver
from common.robot import Robot
from common.scenario import Scenario
from common.sim import SceneConfig
from common.task_control import PostureConfig
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.bench_realtime import deadline_misses, loaded_demo, rtt
from teleteach.runtime import run_inproc


def _stats(samples_us) -> dict:
    x = np.asarray(samples_us, dtype=float)
    return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99))}


def floor_us(n: int = 5000) -> dict:
    """One MuJoCo step with the sponge pressed on the table plus the Pinocchio terms, as a tick
    reads them (``Robot.sense`` and ``PandaSim.step``: state in, all terms, the sponge's
    friction, the step); ``libraries``: the bare library calls alone (``mj_step``,
    ``computeAllTerms``, the tool frame's placement, Jacobian and acceleration)."""
    import mujoco
    import pinocchio as pin

    robot = Robot(PandaConfig(), SceneConfig(table=True), PostureConfig(), (0.45, 0.0, 0.205))
    for _ in range(1000):  # press onto the table first
        robot.sense()
        robot.command(np.array([0.0, 0.0, -12.0]) - 60.0 * robot.xd)
        robot.step()
    sim, dyn = robot.sim, robot.dyn
    m, d, pm, pd, fid = sim.model, sim.data, dyn.model, dyn.data, dyn.frame_id
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    out, bare = np.empty(n), np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        t0 = clock()
        robot.sense()
        sim.step(robot.tau)
        t1 = clock()
        mujoco.mj_step(m, d)
        pin.computeAllTerms(pm, pd, dyn.q, dyn.dq)
        pin.updateFramePlacement(pm, pd, fid)
        pin.getFrameJacobian(pm, pd, fid, lwa)
        pin.getFrameClassicalAcceleration(pm, pd, fid, lwa)
        t2 = clock()
        out[i], bare[i] = t1 - t0, t2 - t1
    return {**_stats(1e6 * out), "libraries": _stats(1e6 * bare)}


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


def dashboard_tick_ratio(scenario: Scenario, seconds: float, repeats: int = 3) -> dict:
    """Both stations in process with the dashboard saving to a file (the default rates)
    against none: wall time per round of both ticks, off and on alternately ``repeats`` times
    (this VM's speed drifts by more than the effect within a minute), and the ratio of the
    sums (``dashboard_tick_ratio``)."""
    from common.dashboard import parse_mode

    walls = {"off": 0.0, "on": 0.0}
    rounds = 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            for name, mode in (("off", "off"), ("on", f"save:{Path(tmp) / 'bench.rrd'}")):
                run = run_inproc(
                    scenario,
                    TeacherConfig(),
                    StudentConfig(),
                    seconds,
                    dashboard=parse_mode(mode),
                    session="bench",
                )
                walls[name] += run.wall_s
            rounds += run.student_loop["ticks"]
    off, on = (1e6 * walls[k] / rounds for k in ("off", "on"))
    return {"off_us": off, "on_us": on, "ratio": on / off}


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


def bench_steps(
    scenario: Scenario, scenario_path, quick: bool = False
) -> list[tuple[str, Callable]]:
    """The benchmarks ``run_bench`` runs, in order: (name, what runs it). ``quick`` shortens
    each (for tests); the quick rolling scenario is its first 2 s."""
    from teleteach.bench_learner import learner_quality, learner_tick_us
    from teleteach.bench_link import hmac_seal_open_us, tls_rtt_over_tcp
    from teleteach.bench_rolling import (
        dough_us,
        kalman_us,
        lwpr_update_us,
        rolling_dashboard_tick_ratio,
        rolling_scenario,
        rolling_student_tick_us,
    )

    return [
        ("floor_us", lambda: floor_us(1000 if quick else 5000)),
        ("learner_tick_us", lambda: learner_tick_us(1.0 if quick else 10.0)),
        ("learner_quality", lambda: learner_quality(periods=4 if quick else 10)),
        ("stations", lambda: stations_inproc(scenario, 1.0 if quick else 10.0)),
        ("rolling_student_tick_us", lambda: rolling_student_tick_us(1 if quick else 3)),
        ("dough_us", lambda: dough_us(1000 if quick else 5000)),
        ("kalman_us", lambda: kalman_us(2000 if quick else 20_000)),
        ("lwpr_update_us", lambda: lwpr_update_us(2000 if quick else 20_000)),
        ("rtt_us", lambda: rtt(200 if quick else 2000)),
        ("deadline_misses", lambda: deadline_misses(scenario_path, 2.0 if quick else 10.0)),
        ("loaded_demo", lambda: loaded_demo(scenario, scenario_path, 3.0 if quick else None)),
        ("paper_scenario", lambda: paper_scenario(scenario, 2.0 if quick else None)),
        ("dashboard", lambda: dashboard_tick_ratio(scenario, 1.0 if quick else 5.0)),
        ("rolling_dashboard", lambda: rolling_dashboard_tick_ratio(1.5 if quick else 8.0)),
        ("netem", lambda: netem_us_per_message(2000 if quick else 20_000)),
        ("tdpa_us_per_message", lambda: tdpa_us_per_message(2000 if quick else 20_000)),
        ("hmac_seal_open_us", lambda: hmac_seal_open_us(2000 if quick else 20_000)),
        ("tls_rtt_over_tcp", lambda: tls_rtt_over_tcp(200 if quick else 2000)),
        ("sweep", lambda: sweep_throughput(scenario, scenario_path, 1.0 if quick else 30.0)),
        ("rolling_scenario", lambda: rolling_scenario(2.0 if quick else None)),
    ]


def run_bench(scenario: Scenario, scenario_path, quick: bool = False, progress=None) -> dict:
    """Every benchmark, in one process run. ``quick`` shortens each (for tests)."""
    from teleteach.bench_rolling import rolling_ratios

    out: dict = {}
    for name, fn in bench_steps(scenario, scenario_path, quick):
        if progress is not None:
            progress(name)
        value = fn()
        if name == "stations":
            out.update(value)
        elif name == "dashboard":
            out["dashboard_tick_ratio"] = value["ratio"]
            out["dashboard_tick_us"] = value
        elif name == "rolling_dashboard":
            out["rolling_dashboard_tick_ratio"] = value["ratio"]
            out["rolling_dashboard_tick_us"] = value
        elif name == "netem":
            out["netem_us_per_message"] = value["impairment"]
            out["netem_vs_decode"] = value
        else:
            out[name] = value
    out.update(rolling_ratios(out))
    out["targets"] = targets(out)
    return out


def targets(b: dict) -> dict:
    """The real-time budget, as ratios of figures of the same run (absolute µs only for the
    learner, the dough and LWPR): each ``{value, bound, met}``."""
    floor, tick = b["floor_us"]["median"], b["station_tick_us"]
    checks = {
        "student_tick_over_floor": (tick["student"]["median"] / floor, "<=", 3.0),
        "teacher_tick_over_floor": (tick["teacher"]["median"] / floor, "<=", 2.0),
        "student_p99_over_median": (tick["student"]["p99"] / tick["student"]["median"], "<=", 3.0),
        "teacher_p99_over_median": (tick["teacher"]["p99"] / tick["teacher"]["median"], "<=", 3.0),
        "learner_mean_us": (b["learner_tick_us"]["mean"], "<=", 20.0),
        "learner_p99_us": (b["learner_tick_us"]["p99"], "<=", 60.0),
        "rtt_project_over_bare": (b["rtt_us"]["ratio"], "<=", 1.3),
        "paper_realtime_factor": (b["paper_scenario"]["realtime_factor"], ">=", 4.0),
        "dashboard_tick_ratio": (b["dashboard_tick_ratio"], "<=", 1.05),
        "rolling_dashboard_tick_ratio": (b["rolling_dashboard_tick_ratio"], "<=", 1.05),
        # P2's rolling student: its tick against the same run's floor and P1's
        "rolling_tick_over_floor": (b["rolling_tick_over_floor"], "<=", 3.0),
        "rolling_over_p1_student": (b["rolling_over_p1_student"], "<=", 1.3),
        "dough_median_us": (b["dough_us"]["median"], "<=", 40.0),
        "lwpr_update_mean_us": (b["lwpr_update_us"]["mean"], "<=", 15.0),
    }
    for role in ("teacher", "student"):
        checks[f"loaded_demo_on_time_{role}"] = (b["loaded_demo"]["on_time"][role], ">=", 0.97)
    out = {}
    for name, (value, op, bound) in checks.items():
        met = value <= bound if op == "<=" else value >= bound
        out[name] = {"value": float(value), "bound": f"{op} {bound:g}", "met": bool(met)}
    return out
