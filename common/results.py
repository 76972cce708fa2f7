"""``results.json`` (SPEC §6) assembled from the two stations' reports, and its summary table."""

from __future__ import annotations

import numpy as np

from common.scenario import Scenario
from common.skill_metrics import skill_metrics

NETEM_NONE = {
    "delay_ms": 0.0,
    "jitter_ms": 0.0,
    "loss": 0.0,
    "burst": 0.0,
    "dup": 0.0,
    "reorder": 0.0,
    "rate_mbit": None,
}


def _skill_entries(scenario: Scenario) -> list[dict]:
    """Per-skill figures of a run without a student trace: nothing reached (null)."""
    return [
        {
            "name": s.name,
            "learned": False,
            "t_start": s.t_start,
            "t_autonomous": None,
            "cycles_to_learn": None,
            "omega_true": s.omega,
            "omega_learned": None,
            "motion_rmse_m": None,
            "force_rmse_n": None,
        }
        for s in scenario.skills
    ]


def skills_from_trace(scenario: Scenario, trace: dict, t0_clock: float | None) -> list[dict]:
    """SPEC §6 per-skill metrics from the student's trace (``t_clock``, ``eta``, ``omega``,
    ``x``, ``f_ext``, ``present``) and the teacher's scenario start on the same clock (both
    stations stamp with the deadline clock: lockstep simulated time, or wall time)."""
    if t0_clock is None or len(trace.get("t_clock", ())) == 0:
        return _skill_entries(scenario)
    t = np.asarray(trace["t_clock"]) - t0_clock
    absent = np.asarray(trace["present"]) < 0.5
    x = np.array(trace["x"], dtype=float)
    fz = np.array(trace["f_ext"], dtype=float)[:, 2]
    x[absent] = np.nan
    fz[absent] = np.nan
    return skill_metrics(
        scenario, t, np.asarray(trace["eta"]), np.asarray(trace["omega"]), x[:, :2], fz
    )


def _network(teacher: dict, student: dict) -> dict:
    """Summed over both directions; ``lost`` = sent by one side and never received by the other."""
    t, s = teacher["network"], student["network"]
    received = t["received"] + s["received"]
    lost = max(t["sent"] - s["received"], 0) + max(s["sent"] - t["received"], 0)
    weights = [
        (n["accepted"], n["mean_delay_ms"]) for n in (t, s) if n["mean_delay_ms"] is not None
    ]
    total = sum(w for w, _ in weights)
    p99s = [n["p99_delay_ms"] for n in (t, s) if n["p99_delay_ms"] is not None]
    return {
        "sent": t["sent"] + s["sent"],
        "received": received,
        "lost": lost,
        "rejected": t["rejected"] + s["rejected"],
        "duplicates": t["duplicates"] + s["duplicates"],
        "reordered": t["reordered"] + s["reordered"],
        "late": t["late"] + s["late"],
        "mean_delay_ms": sum(w * m for w, m in weights) / total if total else None,
        "p99_delay_ms": max(p99s) if p99s else None,
    }


def _loop(teacher: dict, student: dict) -> dict:
    t, s = teacher["loop"], student["loop"]
    return {
        "rate_hz": s["rate_hz"],
        "ticks": t["ticks"] + s["ticks"],
        "overruns": t["overruns"] + s["overruns"],
        "p99_tick_ms": max(t["p99_tick_ms"], s["p99_tick_ms"]),
        "teacher": t,
        "student": s,
    }


def build_results(
    scenario: Scenario,
    transport: str,
    seed: int,
    teacher: dict,
    student: dict,
    wall_s: float,
    netem: dict | None = None,
    tdpa: bool = False,
    skills: list[dict] | None = None,
) -> dict:
    diverged = teacher["bounds"]["diverged"] or student["bounds"]["diverged"]
    return {
        "scenario": scenario.name,
        "transport": transport,
        "seed": seed,
        "netem": dict(netem if netem is not None else NETEM_NONE),
        "tdpa": tdpa,
        "skills": skills if skills is not None else _skill_entries(scenario),
        "teleop": student["teleop"],
        "passivity": {
            "min_channel_energy_j": None,
            "dissipated_j": 0.0,
            "diverged": diverged,
            "tank": student.get("tank"),
        },
        "network": _network(teacher, student),
        "loop": _loop(teacher, student),
        "events": {
            "teacher": teacher["network"]["events"],
            "student": student["network"]["events"],
        },
        "wall_s": wall_s,
        "sim_s": max(teacher["sim_s"], student["sim_s"]),
    }
