"""``teleteach experiment``: run a scenario to its end, per seed, in process or over Zenoh, and
write one ``results.json`` per run (SPEC §6) plus a ``summary.csv`` of all runs."""

from __future__ import annotations

import csv
import dataclasses
import json
import uuid
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from common.results import build_results, skills_from_trace
from common.scenario import Scenario, scenario_namer
from student_station.config import StudentConfig
from student_station.skill_file import SkillLibrary
from teacher_station.config import TeacherConfig
from teleteach.runtime import InprocRun, run_inproc, write_station_outputs

TRANSPORTS = ("inproc", "zenoh")


def inproc_results(run: InprocRun, scenario: Scenario, seed: int) -> dict:
    """``results.json`` of an in-process run."""
    teacher, student = run.teacher.report(), run.student.report()
    teacher["loop"], student["loop"] = run.teacher_loop, run.student_loop
    skills = skills_from_trace(scenario, run.student.trace.arrays(), run.teacher.scenario_t0_clock)
    return build_results(scenario, "inproc", seed, teacher, student, run.wall_s, skills=skills)


def run_one_inproc(
    scenario: Scenario,
    teacher_cfg: TeacherConfig,
    student_cfg: StudentConfig,
    seed: int,
    out: Path,
    duration_s: float | None = None,
    on_progress=None,
) -> dict:
    """One in-process run with the student's sensor noise seeded by ``seed``; writes ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    cfg = dataclasses.replace(
        student_cfg, sensing=dataclasses.replace(student_cfg.sensing, seed=seed)
    )
    duration = scenario.duration_s if duration_s is None else duration_s
    library = SkillLibrary(out / "skills", scenario_namer(scenario))
    every = 1000  # ticks between progress updates

    def on_tick(k: int) -> None:
        if on_progress is not None and k % every == 0:
            on_progress(k * 1e-3)

    run = run_inproc(scenario, teacher_cfg, cfg, duration, on_tick, library=library)
    for station, loop in ((run.teacher, run.teacher_loop), (run.student, run.student_loop)):
        write_station_outputs(station, loop, out)
    results = inproc_results(run, scenario, seed)
    results["skill_files"] = [str(p) for p in library.paths]
    (out / "results.json").write_text(json.dumps(results, indent=2))
    return results


def run_experiment(
    scenario_path: Path,
    scenario: Scenario,
    transport: str,
    seeds: int,
    out: Path,
    config: Path | None,
    teacher_cfg: TeacherConfig,
    student_cfg: StudentConfig,
    student_sets: list[str],
    teacher_sets: list[str],
    console: Console,
    duration_s: float | None = None,
) -> list[dict]:
    """Every seed 0 … seeds−1, one after the other; ``out/<transport>-seed<k>/results.json``."""
    if transport not in TRANSPORTS:
        raise ValueError(f"transport must be one of {', '.join(TRANSPORTS)}, got {transport!r}")
    out.mkdir(parents=True, exist_ok=True)
    duration = scenario.duration_s if duration_s is None else duration_s
    all_results = []
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} s simulated"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console, transient=True) as bar:
        for seed in range(seeds):
            run_dir = out / f"{transport}-seed{seed}"
            task = bar.add_task(f"{scenario.name} {transport} seed {seed}", total=duration)
            if transport == "inproc":

                def on_progress(t_s: float, task=task) -> None:
                    bar.update(task, completed=t_s)

                results = run_one_inproc(
                    scenario, teacher_cfg, student_cfg, seed, run_dir, duration, on_progress
                )
            else:
                from teleteach.demo import run_demo

                results = run_demo(
                    scenario_path,
                    scenario,
                    f"exp-{uuid.uuid4().hex[:8]}",
                    None,
                    duration,
                    run_dir,
                    config,
                    console,
                    seed=seed,
                    student_sets=student_sets,
                    teacher_sets=teacher_sets,
                    progress=False,
                )
            bar.update(task, completed=duration)
            all_results.append(results)
    write_summary_csv(all_results, out / "summary.csv")
    return all_results


def summary_row(results: dict) -> dict:
    """One CSV row: the run and, per skill, learned / cycles / Ω / errors."""
    row = {
        "scenario": results["scenario"],
        "transport": results["transport"],
        "seed": results["seed"],
        "tdpa": results["tdpa"],
        "skills_learned": sum(bool(s["learned"]) for s in results["skills"]),
        "skills": len(results["skills"]),
        "diverged": results["passivity"]["diverged"],
        "lost": results["network"]["lost"],
        "rejected": results["network"]["rejected"],
        "mean_delay_ms": results["network"]["mean_delay_ms"],
        "wall_s": results["wall_s"],
        "sim_s": results["sim_s"],
    }
    for s in results["skills"]:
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
