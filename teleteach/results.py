"""``results.json`` assembled from the two stations' reports, and its summary table."""

from __future__ import annotations

import numpy as np

from common.scenario import Scenario
from common.skill_metrics import skill_metrics
from netem.profile import NetemProfile, parse_profile


def netem_entry(profile: NetemProfile | None) -> dict:
    """results.json ``netem``: the teacher→student settings at top level, the
    profile's label, and the student→teacher settings."""
    profile = profile or parse_profile("none")
    return {
        **profile.to_student.to_dict(),
        "label": profile.label,
        "to_teacher": profile.to_teacher.to_dict(),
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
    """Per-skill metrics from the student's trace (``t_clock``, ``eta``, ``omega``,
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
        # frames dropped before decoding (common.linkauth): forged, corrupt, foreign, replayed
        "auth_failed": t.get("auth_failed", 0) + s.get("auth_failed", 0),
        "replayed": t.get("replayed", 0) + s.get("replayed", 0),
        "mean_delay_ms": sum(w * m for w, m in weights) / total if total else None,
        "p99_delay_ms": max(p99s) if p99s else None,
        # what each direction's netem did (None: not impaired)
        "impairment": {
            "to_student": s.get("impairment"),
            "to_teacher": t.get("impairment"),
        },
    }


def channel_energy_min(teacher_trace: dict, student_trace: dict) -> float | None:
    """The lowest energy the velocity–force channel held over the run, J: the energy both ends
    put in minus what both put out, E_in,t + E_in,s − E_out,t − E_out,s, each end's flows taken
    at the same instant (the traces' shared clock), not as the other end received them.
    Negative: the channel put out energy it never took in (it was active)."""
    tt, ts = np.asarray(teacher_trace.get("t_clock", [])), np.asarray(student_trace["t_clock"])
    if tt.size < 2 or ts.size < 2:
        return None
    both = (ts >= tt[0]) & (ts <= tt[-1])
    if not both.any():
        return None
    e_t = np.asarray(teacher_trace["tdpa_e_in"]) - np.asarray(teacher_trace["tdpa_e_out"])
    e_s = np.asarray(student_trace["tdpa_e_in"]) - np.asarray(student_trace["tdpa_e_out"])
    energy = np.interp(ts[both], tt, e_t) + e_s[both]
    return float(min(energy.min(), 0.0))


def _passivity(teacher: dict, student: dict, diverged: bool, channel_min: float | None) -> dict:
    """TDPA figures (common.passivity): the lowest energy the channel held (``channel_min``,
    from both ends' undelayed flows; else the lowest either end observed, E_in,peer − E_out),
    the passivity controllers' dissipation, and the two-port's own balance at the end."""
    t, s = teacher.get("tdpa"), student.get("tdpa")
    out = {"min_channel_energy_j": None, "dissipated_j": 0.0}
    if t is not None and s is not None:
        observed = min(t["min_observed_j"], s["min_observed_j"])
        out = {
            "min_channel_energy_j": observed if channel_min is None else channel_min,
            "dissipated_j": t["dissipated_j"] + s["dissipated_j"],
            "channel_energy_j": t["e_in_j"] + s["e_in_j"] - t["e_out_j"] - s["e_out_j"],
            "teacher": t,
            "student": s,
        }
    return {**out, "diverged": diverged, "tank": student.get("tank")}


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
    skills: list[dict] | None = None,
    traces: tuple[dict, dict] | None = None,
) -> dict:
    """``netem``: the profile's description (:func:`netem_summary`); TDPA on/off is read from
    the stations' reports (both ends must run it); ``traces``: the teacher's and the student's,
    for the channel's energy from both ends at once."""
    tdpa = all(r.get("tdpa", {}).get("enabled", False) for r in (teacher, student))
    diverged = teacher["bounds"]["diverged"] or student["bounds"]["diverged"]
    return {
        "scenario": scenario.name,
        "transport": transport,
        "seed": seed,
        "netem": netem if netem is not None else netem_entry(None),
        "tdpa": tdpa,
        "skills": skills if skills is not None else _skill_entries(scenario),
        "teleop": student["teleop"],
        "passivity": _passivity(
            teacher, student, diverged, None if traces is None else channel_energy_min(*traces)
        ),
        "safety": {
            role: r.get("safety") for role, r in (("teacher", teacher), ("student", student))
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
