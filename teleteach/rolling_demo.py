"""``teleteach demo|experiment`` on a rolling scenario (P2's dough): the two rolling stations as
processes over Zenoh, or in process; results.json with its ``rolling`` section; the summary.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from common.rolling_spec import RollingScenario
from netem.profile import NetemProfile
from student_station.rolling.config import RollingStudentConfig
from teacher_station.config import TeacherConfig
from teleteach.demo import _start_station, _stop, _wait, compile_kernels, station_command
from teleteach.plots_rolling import plot_rolling
from teleteach.rolling_run import rolling_results, run_rolling_inproc, write_rolling

# each station stops once the scenario is done; this only bounds a run that hangs
MAX_RUN_S = 900.0


def expected_s(scn: RollingScenario) -> float:
    """About how long the scenario takes (the progress bar's length)."""
    per_phase = 4.0  # hover, approach, transitions, retreat
    return sum(per_phase + p.strokes * scn.stroke.duration for p in scn.phases)


def run_rolling_demo(
    scn_path: Path,
    scn: RollingScenario,
    session: str,
    endpoint: str,
    out: Path,
    config: Path | None,
    console: Console,
    seed: int = 0,
    netem: NetemProfile | None = None,
    rerun: str = "off",
    tls: str = "",
) -> dict:
    """The two rolling stations as processes on loopback; their reports merged. ``rerun``: the
    dashboard mode of both, as for the periodic demo (``save:PATH``: the two stations' parts
    merged into PATH; ``serve``: one viewer process both connect to); ``tls``: the stations'
    ``--tls`` folder."""
    from teleteach.demo import _merge_dashboard, _start_viewer, profile_argument, tls_arguments

    out.mkdir(parents=True, exist_ok=True)
    compile_kernels(console)
    console.print(f"demo: rolling scenario {scn.name}, session {session}, student on {endpoint}")
    logs = {role: out / f"{role}.log" for role in ("student", "teacher")}
    sets = {"student": [f"arm.seed={seed}"], "teacher": []}
    extra = {"student": ["--skills", str(out / "skills"), *tls_arguments(tls)]}
    extra["teacher"] = tls_arguments(tls)
    if netem is not None and not netem.is_null:
        for role in extra:
            extra[role] += ["--netem", profile_argument(netem), "--netem-seed", str(seed)]
    server = _start_viewer(rerun, console)
    for role in extra:
        extra[role] += ["--rerun", f"connect:{server.url}" if server is not None else rerun]
    procs: dict[str, subprocess.Popen] = {}
    t0 = time.monotonic()
    try:
        for role in ("student", "teacher"):
            cmd = station_command(
                role, session, endpoint, MAX_RUN_S, out, scn_path, config, sets[role], extra[role]
            )
            procs[role] = _start_station(cmd, logs[role])
        _wait(procs, logs, console, expected_s(scn))
    finally:
        _stop(procs, server, console)
    reports = {r: json.loads((out / f"{r}.json").read_text()) for r in ("teacher", "student")}
    trace = dict(np.load(out / "student_trace.npz"))
    results = rolling_results(
        scn, reports["teacher"], reports["student"], trace, transport="zenoh", seed=seed,
        wall_s=time.monotonic() - t0, loop={r: reports[r]["loop"] for r in reports},
    )  # fmt: skip
    dashboard = _merge_dashboard(rerun)
    if dashboard is not None:
        results["dashboard"] = str(dashboard)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    return results


def run_rolling_experiment(
    scn: RollingScenario,
    out: Path,
    seeds: int,
    teacher_cfg: TeacherConfig,
    student_cfg: RollingStudentConfig,
    netem: NetemProfile | None = None,
    rerun: bool = False,
) -> list[dict]:
    """The scenario in process, once per seed: ``out/seed<k>/results.json`` each (with
    ``rerun``, the dashboard's recording beside it: ``out/seed<k>/dashboard.rrd``)."""
    import dataclasses

    from common.dashboard import parse_mode

    all_results = []
    for k in range(seeds):
        arm = dataclasses.replace(student_cfg.arm, seed=k)
        s_cfg = dataclasses.replace(student_cfg, arm=arm, skills_dir=str(out / f"seed{k}/skills"))
        rrd = f"save:{out / f'seed{k}' / 'dashboard.rrd'}" if rerun else "off"
        teacher, student, info = run_rolling_inproc(
            scn, teacher_cfg, s_cfg, netem, k, dashboard=parse_mode(rrd), session=f"seed{k}"
        )
        results = rolling_results(
            scn, teacher.report(), student.report(), student.trace.arrays(),
            transport="inproc", seed=k, **info,
        )  # fmt: skip
        if rerun:
            results["dashboard"] = str(out / f"seed{k}" / "dashboard.rrd")
        write_rolling(out / f"seed{k}", results, teacher, student)
        plot_rolling(out / f"seed{k}", out / f"seed{k}")
        all_results.append(results)
    return all_results


def print_rolling(results: dict, console: Console) -> None:
    """One row a phase: dough, control, f_y max, f_z mean, stuck, finished, verdict."""
    table = Table(title=f"rolling: {results['scenario']} over {results.get('transport', '?')}")
    for name in ("phase", "σ_y Pa", "f_y max N", "f_z N", "thinner", "stuck", "expect"):
        table.add_column(name, justify="left" if name == "phase" else "right", no_wrap=True)
    for p in results["rolling"]["phases"]:
        table.add_row(
            p["name"], f"{p['dough']['yield_pa']:.0f}", f"{p['fy_max_n']:.2f}",
            f"{p['fz_mean_n']:.2f}", f"{100 * p['thinning']:.0f}%", "yes" if p["stuck"] else "no",
            "pass" if p["expect"]["passed"] else "FAIL",
        )  # fmt: skip
    console.print(table)
    k = results["rolling"]["kalman"]
    if k["reduction"] is not None:
        console.print(
            f"force noise {k['noise_raw_n']:.2f} N raw, {k['noise_filtered_n']:.2f} N filtered "
            f"(×{k['reduction']:.1f}); skills: {', '.join(results['rolling']['library']) or '—'}"
        )
