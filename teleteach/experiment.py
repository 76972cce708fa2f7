"""``teleteach experiment``: a sweep of network-impairment profiles × TDPA on/off × seeds, each run
to the scenario's end, in process (in parallel over the cores) or over Zenoh (one at a time).

Each run writes ``<out>/<run>/results.json`` beside its traces and skills; a run whose
``results.json`` is already there is not redone (the sweep is resumable). The sweep writes
``summary.csv`` (one row per run) and PNG plots against delay and loss.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import uuid
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from common.scenario import Scenario, scenario_namer
from netem.profile import NetemProfile, parse_profile
from student_station.config import StudentConfig
from student_station.skill_file import SkillLibrary
from teacher_station.config import TeacherConfig
from teleteach.results import build_results, netem_entry, skills_from_trace
from teleteach.runtime import InprocRun, run_inproc, write_station_outputs
from teleteach.summary import summary_row, write_summary_csv

TRANSPORTS = ("inproc", "zenoh")
TDPA_CHOICES = {"on": (True,), "off": (False,), "both": (False, True)}


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep."""

    profile: NetemProfile
    tdpa: bool
    seed: int

    def name(self, transport: str) -> str:
        slug = re.sub(r"[^A-Za-z0-9.%=]+", "_", self.profile.label).replace("%", "pct")
        return f"{transport}-{slug}-tdpa-{'on' if self.tdpa else 'off'}-seed{self.seed}"


def sweep(profiles: list[str], tdpa: str, seeds: int) -> list[RunSpec]:
    """Every profile × TDPA setting × seed 0 … seeds−1 (bad profiles raise NetemError)."""
    if tdpa not in TDPA_CHOICES:
        raise ValueError(f"--tdpa must be one of {', '.join(TDPA_CHOICES)}, got {tdpa!r}")
    parsed = [parse_profile(p) for p in (profiles or ["none"])]
    return [
        RunSpec(p, on, seed) for p in parsed for on in TDPA_CHOICES[tdpa] for seed in range(seeds)
    ]


def with_tdpa(cfg, on: bool):
    return dataclasses.replace(cfg, tdpa=dataclasses.replace(cfg.tdpa, enabled=on))


def inproc_results(
    run: InprocRun, scenario: Scenario, seed: int, profile: NetemProfile | None = None
) -> dict:
    """``results.json`` of an in-process run."""
    teacher, student = run.teacher.report(), run.student.report()
    teacher["loop"], student["loop"] = run.teacher_loop, run.student_loop
    trace = run.student.trace.arrays()
    skills = skills_from_trace(scenario, trace, run.teacher.scenario_t0_clock)
    return build_results(
        scenario,
        "inproc",
        seed,
        teacher,
        student,
        run.wall_s,
        netem=netem_entry(profile),
        skills=skills,
        traces=(run.teacher.trace.arrays(), trace),
    )


def run_one_inproc(
    scenario: Scenario,
    teacher_cfg: TeacherConfig,
    student_cfg: StudentConfig,
    seed: int,
    out: Path,
    duration_s: float | None = None,
    on_progress=None,
    profile: NetemProfile | None = None,
    rerun: bool = False,
) -> dict:
    """One in-process run, the student's sensor noise and the impairment seeded by ``seed``;
    writes ``out`` (with ``rerun``, the dashboard's recording too: ``out/dashboard.rrd``)."""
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

    dashboard = None
    if rerun:
        from common.dashboard import parse_mode

        dashboard = parse_mode(f"save:{out / 'dashboard.rrd'}")
    run = run_inproc(
        scenario,
        teacher_cfg,
        cfg,
        duration,
        on_tick,
        library=library,
        netem=profile,
        net_seed=seed,
        dashboard=dashboard,
        session=out.name,
    )
    for station, loop in ((run.teacher, run.teacher_loop), (run.student, run.student_loop)):
        write_station_outputs(station, loop, out)
    results = inproc_results(run, scenario, seed, profile)
    results["skill_files"] = [str(p) for p in library.paths]
    (out / "results.json").write_text(json.dumps(results, indent=2))
    return results


def _finished(run_dir: Path) -> dict | None:
    """The results of a run already done (resuming a sweep), or None."""
    path = run_dir / "results.json"
    try:
        results = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return results if isinstance(results, dict) and "skills" in results else None


def _run_spec(scenario, teacher_cfg, student_cfg, spec, run_dir, duration, on_progress, rerun):
    """One run of a sweep, in process: its TDPA setting, seed and profile."""
    return run_one_inproc(
        scenario,
        with_tdpa(teacher_cfg, spec.tdpa),
        with_tdpa(student_cfg, spec.tdpa),
        spec.seed,
        run_dir,
        duration,
        on_progress,
        spec.profile,
        rerun,
    )


def _worker(args) -> dict:
    """:func:`_run_spec` in a worker process; progress goes through ``queue``."""
    scenario, teacher_cfg, student_cfg, spec, run_dir, duration, queue, key, rerun = args

    def on_progress(t_s: float) -> None:
        queue.put((key, t_s))

    return _run_spec(
        scenario, teacher_cfg, student_cfg, spec, run_dir, duration, on_progress, rerun
    )


def run_experiment(
    scenario_path: Path,
    scenario: Scenario,
    transport: str,
    runs: list[RunSpec],
    out: Path,
    config: Path | None,
    teacher_cfg: TeacherConfig,
    student_cfg: StudentConfig,
    student_sets: list[str],
    teacher_sets: list[str],
    console: Console,
    duration_s: float | None = None,
    jobs: int | None = None,
    rerun: bool = False,
    tls: str = "",
) -> list[dict]:
    """Every run of ``runs`` into ``out/<run>/``; in process ``jobs`` at a time (default: one
    per core), over Zenoh one at a time. Returns every run's results, in ``runs`` order."""
    if transport not in TRANSPORTS:
        raise ValueError(f"transport must be one of {', '.join(TRANSPORTS)}, got {transport!r}")
    out.mkdir(parents=True, exist_ok=True)
    duration = scenario.duration_s if duration_s is None else duration_s
    dirs = [out / spec.name(transport) for spec in runs]
    results: list[dict | None] = [_finished(d) for d in dirs]
    todo = [i for i, r in enumerate(results) if r is None]
    if len(todo) < len(runs):
        console.print(f"experiment: {len(runs) - len(todo)} of {len(runs)} runs already done")
    with _progress_bar(console) as bar:
        task = bar.add_task(
            f"{scenario.name} {transport}: {len(todo)} runs", total=duration * len(todo)
        )
        if transport == "inproc":
            _run_inproc_pool(
                scenario,
                teacher_cfg,
                student_cfg,
                runs,
                dirs,
                todo,
                duration,
                results,
                bar,
                task,
                jobs,
                rerun,
            )
        else:
            demo_args = (scenario_path, scenario, config, console, student_sets, teacher_sets, tls)
            _run_zenoh(demo_args, runs, dirs, todo, duration, results, bar, task, rerun)
    done = [r for r in results if r is not None]
    _write_sweep(done, out)
    return done


def _progress_bar(console: Console) -> Progress:
    """The sweep's progress bar, in seconds simulated."""
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} s simulated"),
        TimeRemainingColumn(),
    )
    return Progress(*columns, console=console, transient=True)


def _run_zenoh(demo_args, runs, dirs, todo, duration, results, bar, task, rerun) -> None:
    """The runs ``todo`` over Zenoh, one at a time (two station processes each)."""
    from teleteach.demo import run_demo

    scenario_path, scenario, config, console, student_sets, teacher_sets, tls = demo_args
    for i in todo:
        spec = runs[i]
        results[i] = run_demo(
            scenario_path,
            scenario,
            f"exp-{uuid.uuid4().hex[:8]}",
            None,
            duration,
            dirs[i],
            config,
            console,
            seed=spec.seed,
            student_sets=student_sets,
            teacher_sets=teacher_sets,
            progress=False,
            netem=spec.profile,
            tdpa=spec.tdpa,
            rerun=f"save:{dirs[i] / 'dashboard.rrd'}" if rerun else "off",
            tls=tls,
        )
        bar.update(task, advance=duration)


def _write_sweep(done: list[dict], out: Path) -> None:
    """The sweep's ``summary.csv`` and plots in ``out``."""
    write_summary_csv(done, out / "summary.csv")
    from teleteach.plots import plot_sweep

    plot_sweep([summary_row(r) for r in done], out)


def _run_inproc_pool(
    scenario,
    teacher_cfg,
    student_cfg,
    runs,
    dirs,
    todo,
    duration,
    results,
    bar,
    task,
    jobs,
    rerun=False,
) -> None:
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    if jobs == 1:  # in this process: no pickling, the progress bar fed directly
        for i in todo:
            base = bar.tasks[task].completed

            def progress(t_s: float, base=base) -> None:
                bar.update(task, completed=base + t_s)

            results[i] = _run_spec(
                scenario, teacher_cfg, student_cfg, runs[i], dirs[i], duration, progress, rerun
            )
            bar.update(task, completed=base + duration)
        return
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # a clean interpreter per worker (no forked MuJoCo state)
    with ctx.Manager() as manager, ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        progress_q = manager.Queue()
        futures = {
            pool.submit(
                _worker,
                (
                    scenario,
                    teacher_cfg,
                    student_cfg,
                    runs[i],
                    dirs[i],
                    duration,
                    progress_q,
                    i,
                    rerun,
                ),
            ): i
            for i in todo
        }
        _collect(futures, progress_q, results, duration, bar, task)


def _collect(futures: dict, progress_q, results: list, duration: float, bar, task) -> None:
    """Wait for the pool's runs (``futures``: future → run index) into ``results``, feeding
    the progress bar from the workers' ``progress_q``; a failed run raises with its reason."""
    import queue as queue_mod

    seen = dict.fromkeys(futures.values(), 0.0)
    pending = set(futures)
    while pending:
        finished = {f for f in pending if f.done()}
        for f in finished:
            i = futures[f]
            results[i] = f.result()
            seen[i] = duration
        pending -= finished
        try:
            while True:
                key, t_s = progress_q.get(timeout=0.2 if pending else 0.0)
                if results[key] is None:
                    seen[key] = max(seen[key], t_s)
        except queue_mod.Empty:
            pass
        bar.update(task, completed=sum(seen.values()))
