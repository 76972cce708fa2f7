"""``summary.csv`` of a sweep: one row per run, from its ``results.json``."""

from __future__ import annotations

import csv
from pathlib import Path


def _mean(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return sum(values) / len(values) if values else None


def summary_row(results: dict) -> dict:
    """One CSV row: the run (profile, TDPA, seed), per skill learned / cycles / Ω / errors, and
    the passivity and network figures."""
    netem, net, pas = results["netem"], results["network"], results["passivity"]
    skills = results["skills"]
    row = {
        "scenario": results["scenario"],
        "transport": results["transport"],
        "profile": netem.get("label", "none"),
        "delay_ms": netem.get("delay_ms"),
        "jitter_ms": netem.get("jitter_ms"),
        "loss": netem.get("loss"),
        "burst": netem.get("burst"),
        "tdpa": results["tdpa"],
        "seed": results["seed"],
        "skills_learned": sum(bool(s["learned"]) for s in skills),
        "skills": len(skills),
        "mean_cycles": _mean([s["cycles_to_learn"] for s in skills]),
        "mean_motion_rmse_m": _mean([s["motion_rmse_m"] for s in skills]),
        "mean_force_rmse_n": _mean([s["force_rmse_n"] for s in skills]),
        "diverged": pas["diverged"],
        "min_channel_energy_j": pas["min_channel_energy_j"],
        "dissipated_j": pas["dissipated_j"],
        "sent": net["sent"],
        "received": net["received"],
        "lost": net["lost"],
        "rejected": net["rejected"],
        "duplicates": net["duplicates"],
        "reordered": net["reordered"],
        "late": net["late"],
        "mean_delay_ms": net["mean_delay_ms"],
        "p99_delay_ms": net["p99_delay_ms"],
        "teleop_xy_rmse_m": results["teleop"]["xy_rmse_m"],
        "teleop_force_rmse_n": results["teleop"]["force_rmse_n"],
        "wall_s": results["wall_s"],
        "sim_s": results["sim_s"],
    }
    for s in skills:
        for key in ("learned", "cycles_to_learn", "omega_learned", "motion_rmse_m", "force_rmse_n"):
            row[f"{s['name']}.{key}"] = s[key]
    return row


def write_summary_csv(all_results: list[dict], path: Path) -> Path:
    rows = [summary_row(r) for r in all_results]
    fields: list[str] = []
    for row in rows:
        fields += [k for k in row if k not in fields]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return path
