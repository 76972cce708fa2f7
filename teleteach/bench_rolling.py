"""P2's rolling benchmarks: the dough's step, the force filter, the correction learner's update,
the rolling student's tick, and the dough scenario in process (docs/performance.md).

Each function times the product's own calls from the outside (per call, on
``time.perf_counter``) and returns a small dict of figures in µs.
"""

from __future__ import annotations

import math
import time

import numpy as np

from common.dough import Dough, DoughConfig, RollerConfig
from common.sim_model import SceneConfig
from student_station.correction.lwpr import ALPHA_X, LWPR1D
from student_station.kalman import ForceKalman, ForceKalmanConfig
from student_station.rolling.arm import RollingArm, RollingArmConfig
from student_station.rolling.controller import Stage
from student_station.rolling.reference import StrokeReference

DT = 0.001
CENTER = (0.50, 0.0)  # the dough's centre on the table, as in scenarios/dough.toml
PRESS_N = 5.0  # the demonstration's press (scenarios/dough.toml's fz)
AMPLITUDE_M, DURATION_S = 0.06, 2.4  # scenarios/dough.toml's [stroke]


def _stats(samples_us) -> dict:
    x = np.asarray(samples_us, dtype=float)
    return {
        "median": float(np.median(x)),
        "p99": float(np.percentile(x, 99)),
        "mean": float(np.mean(x)),
    }


def dough_us(n: int = 5000, speed_m_s: float = 0.05) -> dict:
    """``Dough.step_into`` alone: a pin rolling at ``speed_m_s`` back and forth over ±7 cm of
    a medium dough (``DoughConfig()``), pressed with 5 N by a 5 kg carriage on z (critically
    damped, integrated outside the timed call). ``fz_mean_n``: the dough's mean push on the
    pin over the timed calls."""
    roller, table_z = RollerConfig(), SceneConfig().table_height_m
    cfg = DoughConfig()
    dough = Dough(cfg, roller, CENTER, table_z)
    mass_kg = 5.0
    damping = 2.0 * math.sqrt(mass_kg * 2000.0)
    pos = np.array([CENTER[0], CENTER[1] - 0.07, table_z + cfg.thickness_m + roller.radius_m])
    vel = np.zeros(3)
    out, fz = np.empty(n), np.empty(n)
    clock = time.perf_counter
    settle = 500  # ticks pressing at the stroke's start before the pin rolls
    for i in range(settle + n):
        if i >= settle:  # y: a triangle wave between ±7 cm
            s = ((i - settle) * DT * speed_m_s) % 0.28
            pos[1] = CENTER[1] - 0.07 + (s if s < 0.14 else 0.28 - s)
            vel[1] = speed_m_s if s < 0.14 else -speed_m_s
        t0 = clock()
        dough.step_into(pos, vel, DT)
        t1 = clock()
        vel[2] += (-PRESS_N + dough.force[2] - damping * vel[2]) / mass_kg * DT
        pos[2] += vel[2] * DT
        if i >= settle:
            out[i - settle], fz[i - settle] = t1 - t0, dough.force[2]
    return {**_stats(1e6 * out), "calls": n, "fz_mean_n": float(fz.mean())}


def kalman_us(n: int = 20_000, seed: int = 0) -> dict:
    """``ForceKalman.step`` per call at the nominal dt (its steady-state gain) on a noisy
    pressing force (5 N plus a 1 Hz 2 N sine, the sensor's 0.4 N noise)."""
    kf = ForceKalman(ForceKalmanConfig())
    rng = np.random.default_rng(seed)
    t = DT * np.arange(n)
    z = rng.normal(0.0, 0.4, (n, 3))
    z[:, 2] += -PRESS_N + 2.0 * np.sin(2.0 * math.pi * t)
    kf.step(z[0], DT)  # the first measurement initialises the estimate
    out = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        t0 = clock()
        kf.step(z[i], DT)
        out[i] = clock() - t0
    return {**_stats(1e6 * out), "calls": n, "steady": bool(kf.steady)}


def lwpr_update_us(n: int = 20_000, hz: float = 250.0, seed: int = 0) -> dict:
    """``LWPR1D.update`` per sample on the correction learner's model (``on_phase``, K = 50):
    the DMP phase x = exp(−α_x t/τ) of 2.4 s strokes sampled at ``hz`` (the learner's rate),
    the target a smooth force correction (N) plus noise. ``fields_per_update``: the mean number
    of receptive fields that took a sample."""
    model = LWPR1D.on_phase(n_fields=50)
    rng = np.random.default_rng(seed)
    t = (np.arange(n) / hz) % DURATION_S
    x = np.exp(-ALPHA_X * t / DURATION_S)
    y = 2.0 + 0.8 * np.sin(2.0 * math.pi * x) + rng.normal(0.0, 0.3, n)
    out = np.empty(n)
    taken = 0
    clock = time.perf_counter
    for i in range(n):
        xi, yi = float(x[i]), float(y[i])
        t0 = clock()
        k = model.update(xi, yi)
        out[i] = clock() - t0
        taken += k
    return {**_stats(1e6 * out), "calls": n, "fields_per_update": taken / n}


def rolling_student_tick_us(strokes: int = 3, seed: int = 0) -> dict:
    """``RollingArm.tick`` (sense, filter, hybrid control, reflexes, dough and MuJoCo step) per
    tick while rolling (stage ROLL), in a loop like ``run_solo``'s: a medium dough, the
    scenario's stroke pressing 5 N for ``strokes`` strokes. ``all_stages``: every tick of the
    phase (hover, approach, transitions, retreat included)."""
    cfg = RollingArmConfig(seed=seed)
    z = cfg.scene.table_height_m + DoughConfig().thickness_m + cfg.roller.radius_m
    reference = StrokeReference(CENTER, z, AMPLITUDE_M, DURATION_S, strokes, -PRESS_N)
    above = reference.start().copy()
    above[2] += 0.03  # scenarios/dough.toml's hover
    arm = RollingArm(cfg, CENTER, above)
    arm.place(DoughConfig())
    arm.start(0.0, above)
    ctl = arm.control
    n_max = int((strokes * DURATION_S + 20.0) / arm.dt)
    out, stage = np.empty(n_max), np.empty(n_max, dtype=int)
    ref = reference.at(0.0)
    n, t = 0, 0.0
    clock = time.perf_counter
    while ctl.stage != Stage.DONE and n < n_max:
        if ctl.rolling and ctl.stage != Stage.TRANSITION_IN:
            ref = reference.at(t - ctl.t_roll)
            if ref.done:
                ctl.end_roll(t)
        stage[n] = int(ctl.stage)
        t0 = clock()
        arm.tick(t, ref.x, ref.xd, ref.xdd, ref.f)
        out[n] = clock() - t0
        n += 1
        t += arm.dt
    us, stage = 1e6 * out[:n], stage[:n]
    roll = stage == int(Stage.ROLL)
    return {
        **_stats(us[roll]),
        "ticks": int(roll.sum()),
        "all_stages": _stats(us),
        "sim_s": n * arm.dt,
        "stuck": bool(ctl.stuck),
    }


def rolling_ratios(b: dict) -> dict:
    """The rolling tick's median over the floor's and over P1's student tick of the same run."""
    tick = b["rolling_student_tick_us"]["median"]
    return {
        "rolling_tick_over_floor": tick / b["floor_us"]["median"],
        "rolling_over_p1_student": tick / b["station_tick_us"]["student"]["median"],
    }


def rolling_scenario(max_s: float | None = None) -> dict:
    """``scenarios/dough.toml`` in process, both stations in lockstep (``run_rolling_inproc``),
    to its end or to ``max_s`` simulated s: wall time against simulated time, the phases done
    and passed, and the student station's sections of a tick over the whole run (the arm's tick
    is in ``control``)."""
    from common.rolling_scenario import load_rolling_scenario
    from common.scenario import bundled_scenario
    from student_station.rolling.config import RollingStudentConfig
    from teacher_station.config import TeacherConfig
    from teleteach.rolling_run import rolling_results, run_rolling_inproc

    scn = load_rolling_scenario(bundled_scenario("dough.toml"))
    kw = {} if max_s is None else {"max_s": max_s}
    teacher, student, run = run_rolling_inproc(scn, TeacherConfig(), RollingStudentConfig(), **kw)
    results = rolling_results(
        scn, teacher.report(), student.report(), student.trace.arrays(), **run
    )
    phases = results["rolling"]["phases"]
    sections = {k: v for k, v in student.timer.summary_us().items() if v["p99"] > 0.0}
    return {
        "scenario": scn.name,
        "sim_s": run["sim_s"],
        "wall_s": run["wall_s"],
        "realtime_factor": run["sim_s"] / run["wall_s"],
        "phases": len(scn.phases),
        "phases_done": len(phases),
        "phases_passed": sum(bool(p["expect"]["passed"]) for p in phases),
        "phases_failed": [p["name"] for p in phases if not p["expect"]["passed"]],
        "student_sections_us": sections,  # the sections the rolling station times
    }


def rolling_dashboard_tick_ratio(seconds: float = 8.0, repeats: int = 3) -> dict:
    """Both rolling stations in process (``scenarios/dough.toml`` from its start, ``seconds``
    simulated: the hover, the landing and the teleoperated strokes) with the dashboard saving
    to a file (the default rates) against none: wall time per round of both ticks, off and on
    alternately ``repeats`` times, and the ratio of the sums (``rolling_dashboard_tick_ratio``);
    ``student_logging_p99_us``: the p99 of the student's logging section, off and on."""
    import tempfile
    from pathlib import Path

    from common.dashboard import parse_mode
    from common.rolling_scenario import load_rolling_scenario
    from common.scenario import bundled_scenario
    from student_station.rolling.config import RollingStudentConfig
    from teacher_station.config import TeacherConfig
    from teleteach.rolling_run import run_rolling_inproc

    scn = load_rolling_scenario(bundled_scenario("dough.toml"))
    walls, ticks = {"off": 0.0, "on": 0.0}, {"off": 0, "on": 0}
    p99 = {"off": 0.0, "on": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            for name, mode in (("off", "off"), ("on", f"save:{Path(tmp) / 'bench.rrd'}")):
                _, student, run = run_rolling_inproc(
                    scn, TeacherConfig(), RollingStudentConfig(), max_s=seconds,
                    dashboard=parse_mode(mode), session="bench",
                )  # fmt: skip
                walls[name] += run["wall_s"]
                ticks[name] += student.k
                p99[name] = max(p99[name], student.timer.summary_us()["logging"]["p99"])
    off, on = (1e6 * walls[k] / ticks[k] for k in ("off", "on"))
    return {"off_us": off, "on_us": on, "ratio": on / off, "student_logging_p99_us": p99}
