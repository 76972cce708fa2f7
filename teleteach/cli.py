"""The ``teleteach`` command line: stations, the demo, the benchmarks."""

from __future__ import annotations

import sys
import time
import uuid
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from common.config import load_config
from common.errors import ConfigError, TeleteachError
from common.scenario import default_scenario_path, load_scenario
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.cli_helpers import _dashboard, _fail, _impairment, _run_station, _tdpa_sets, console
from teleteach.cli_link import certs, record, replay, router
from teleteach.cli_options import (
    ConfigOpt,
    ConnectOpt,
    DurationOpt,
    ListenOpt,
    NetemOpt,
    NetemSeedOpt,
    OutOpt,
    RerunOpt,
    ResumeOpt,
    ScenarioOpt,
    SessionOpt,
    SetOpt,
    SkillOpt,
    SkillsDirOpt,
    TdpaOpt,
    TlsOpt,
    WaitOpt,
)
from teleteach.cli_rolling import (
    roll_eval,
    rolling_demo,
    rolling_experiment,
    rolling_scenario_or_none,
    run_rolling_station,
)

app = typer.Typer(
    help="Tele-teaching of periodic tactile skills between two simulated Franka Pandas.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.command()
def student(
    session: SessionOpt = "teleteach",
    config: ConfigOpt = None,
    connect: ConnectOpt = None,
    listen: ListenOpt = None,
    duration: DurationOpt = None,
    out: OutOpt = None,
    set_: SetOpt = None,
    wait_peer: WaitOpt = 60.0,
    skill: SkillOpt = None,
    skills: SkillsDirOpt = None,
    resume: ResumeOpt = False,
    scenario: Annotated[
        Path | None, typer.Option(help="Scenario the teacher runs (names the saved skills).")
    ] = None,
    netem: NetemOpt = None,
    netem_seed: NetemSeedOpt = 0,
    tdpa: TdpaOpt = None,
    rerun: RerunOpt = "off",
    tls: TlsOpt = "",
) -> None:
    """Run the student station (the robot on the table) in real time over Zenoh."""
    from student_station.station import StudentStation
    from teleteach.resume import student_skills

    try:
        rolling = rolling_scenario_or_none(scenario)
        if rolling is not None:
            return run_rolling_station("student", rolling, dict(locals()))
        cfg = load_config(StudentConfig, config, "student", [*(set_ or ()), *_tdpa_sets(tdpa)])
        impairment = _impairment(netem, "student", netem_seed)
        start, library = student_skills(skill, skills, scenario, resume, console.print)

        def build(transport, dashboard):
            st = StudentStation(
                cfg,
                transport,
                skill=start,
                on_autonomous=library.save if library is not None else None,
                impairment=impairment,
                dashboard=dashboard,
            )
            return st, 3600.0

        try:
            _run_station(
                "student", build, session, config, connect, listen, duration, out, wait_peer,
                rerun, tls,
            )  # fmt: skip
        finally:
            if library is not None:
                for path in library.flush():
                    console.print(f"student: saved skill {path}")
    except TeleteachError as exc:
        raise _fail(exc) from None


@app.command()
def teacher(
    session: SessionOpt = "teleteach",
    config: ConfigOpt = None,
    connect: ConnectOpt = None,
    listen: ListenOpt = None,
    duration: DurationOpt = None,
    scenario: ScenarioOpt = None,
    out: OutOpt = None,
    set_: SetOpt = None,
    wait_peer: WaitOpt = 60.0,
    netem: NetemOpt = None,
    netem_seed: NetemSeedOpt = 0,
    tdpa: TdpaOpt = None,
    rerun: RerunOpt = "off",
    tls: TlsOpt = "",
) -> None:
    """Run the teacher station (the scripted operator on the teacher robot) in real time."""
    from teacher_station.station import TeacherStation

    try:
        rolling = rolling_scenario_or_none(scenario)
        if rolling is not None:
            return run_rolling_station("teacher", rolling, dict(locals()))
        cfg = load_config(TeacherConfig, config, "teacher", [*(set_ or ()), *_tdpa_sets(tdpa)])
        scn = load_scenario(scenario or default_scenario_path())
        impairment = _impairment(netem, "teacher", netem_seed)

        def build(transport, dashboard):
            station = TeacherStation(
                cfg, scn, transport, impairment=impairment, dashboard=dashboard
            )
            return station, scn.duration_s

        _run_station(
            "teacher", build, session, config, connect, listen, duration, out, wait_peer, rerun,
            tls,
        )  # fmt: skip
    except TeleteachError as exc:
        raise _fail(exc) from None


@app.command()
def demo(
    scenario: ScenarioOpt = None,
    session: Annotated[
        str | None, typer.Option(help="Session name (default: a fresh one).")
    ] = None,
    listen: Annotated[
        str | None,
        typer.Option(
            help="Endpoint the student listens on and the teacher connects to "
            "(default: tcp/127.0.0.1:<free port>)."
        ),
    ] = None,
    duration: DurationOpt = None,
    out: Annotated[Path | None, typer.Option(help="Folder for results.json.")] = None,
    config: ConfigOpt = None,
    netem: NetemOpt = None,
    seed: Annotated[int, typer.Option(help="Seed of the sensor noise and the impairment.")] = 0,
    tdpa: TdpaOpt = None,
    rerun: Annotated[
        str | None,
        typer.Option(
            "--rerun",
            help="Live dashboard: spawn, serve, connect[:URL], save:PATH.rrd or off "
            "(default: save:<out>/dashboard.rrd).",
        ),
    ] = None,
    tls: TlsOpt = "",
) -> None:
    """Run both stations as two processes over Zenoh on loopback and summarise the run."""
    from netem.profile import parse_profile
    from teleteach.demo import print_summary, run_demo

    try:
        scn_path = scenario or default_scenario_path()
        rolling = rolling_scenario_or_none(scn_path)
        if rolling is not None:
            return rolling_demo(rolling, scn_path, dict(locals()))
        scn = load_scenario(scn_path)
        t_cfg = load_config(TeacherConfig, config, "teacher")
        from common.reach import check_reach

        check_reach(scn, t_cfg.start_z_m, t_cfg.safety.reach_fraction, t_cfg.panda)
        profile = parse_profile(netem) if netem else None
        _tdpa_sets(tdpa)  # validates
        session = session or f"demo-{uuid.uuid4().hex[:8]}"
        out = out or Path("runs") / time.strftime(f"demo-%Y%m%d-%H%M%S-{session[-4:]}")
        rerun = rerun or f"save:{out / 'dashboard.rrd'}"
        _dashboard(rerun, config)  # validates
        results = run_demo(
            scn_path,
            scn,
            session,
            listen,
            duration,
            out,
            config,
            console,
            seed=seed,
            netem=profile,
            tdpa=None if tdpa is None else tdpa == "on",
            rerun=rerun,
            tls=tls,
        )
    except TeleteachError as exc:
        raise _fail(exc) from None
    print_summary(results, Console())
    Console().print(f"results: {out / 'results.json'}")
    if results.get("dashboard"):
        Console().print(
            f"dashboard: {results['dashboard']} (watch it: uv run rerun {results['dashboard']})"
        )


@app.command()
def experiment(
    scenario: ScenarioOpt = None,
    transport: Annotated[
        str, typer.Option(help="inproc: both stations in lockstep in this process; zenoh: two.")
    ] = "inproc",
    seeds: Annotated[int, typer.Option(min=1, help="Runs with seeds 0 … K−1.")] = 1,
    out: Annotated[Path, typer.Option(help="Folder for each run and summary.csv.")] = Path(
        "runs/experiment"
    ),
    duration: Annotated[
        float | None, typer.Option(help="Simulated seconds per run (default: the scenario's).")
    ] = None,
    config: ConfigOpt = None,
    set_student: Annotated[
        list[str] | None, typer.Option("--set-student", help="Student config override.")
    ] = None,
    set_teacher: Annotated[
        list[str] | None, typer.Option("--set-teacher", help="Teacher config override.")
    ] = None,
    netem: Annotated[
        list[str] | None,
        typer.Option(
            help="Impairment profile to sweep (repeat for several): tc-netem style "
            "'delay=50ms,loss=5%', 'A | B' per direction, or a .toml file. Default: none."
        ),
    ] = None,
    tdpa: Annotated[
        str, typer.Option(help="Passivity controllers: on, off, or both (each profile twice).")
    ] = "off",
    jobs: Annotated[
        int | None, typer.Option(min=1, help="In-process runs at a time (default: one per core).")
    ] = None,
    rerun: Annotated[
        str,
        typer.Option(
            "--rerun", help="save: log each run to dashboard.rrd beside its results.json; off."
        ),
    ] = "off",
    tls: TlsOpt = "",
) -> None:
    """Sweep impairment profiles × TDPA × seeds: results.json per run, summary.csv, plots.
    Runs already done in --out are not redone."""
    from teleteach.demo import print_summary
    from teleteach.experiment import TDPA_CHOICES, run_experiment, sweep

    try:
        if transport not in ("inproc", "zenoh"):
            raise ConfigError(f"--transport must be inproc or zenoh, got {transport!r}")
        if tdpa not in TDPA_CHOICES:
            raise ConfigError(f"--tdpa must be on, off or both, got {tdpa!r}")
        if rerun not in ("off", "save"):
            raise ConfigError(f"--rerun for an experiment must be save or off, got {rerun!r}")
        if tls and transport != "zenoh":
            raise ConfigError("--tls secures a link between processes: use --transport zenoh")
        scn_path = scenario or default_scenario_path()
        rolling = rolling_scenario_or_none(scn_path)
        if rolling is not None:
            return rolling_experiment(rolling, scn_path, dict(locals()))
        scn = load_scenario(scn_path)
        s_cfg = load_config(StudentConfig, config, "student", set_student or ())
        t_cfg = load_config(TeacherConfig, config, "teacher", set_teacher or ())
        from common.reach import check_reach

        check_reach(scn, t_cfg.start_z_m, t_cfg.safety.reach_fraction, t_cfg.panda)
        runs = sweep(list(netem or ()), tdpa, seeds)
        all_results = run_experiment(
            scn_path, scn, transport, runs, out, config, t_cfg, s_cfg, list(set_student or ()),
            list(set_teacher or ()), console, duration, jobs, rerun == "save", tls,
        )  # fmt: skip
    except TeleteachError as exc:
        raise _fail(exc) from None
    for results in all_results:
        print_summary(results, Console())
    Console().print(f"results: {out}/<run>/results.json, summary: {out / 'summary.csv'}")


@app.command()
def learn(
    recording: Annotated[Path, typer.Argument(help="CSV with header t,x,y,z,fx,fy,fz (s, m, N).")],
    out: Annotated[Path, typer.Option(help="Skill file to write (msgpack).")] = Path(
        "skill.msgpack"
    ),
    report: Annotated[Path | None, typer.Option(help="Report JSON to write.")] = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
) -> None:
    """Learn a periodic skill offline from a recorded demonstration (docs/usage.md)."""
    import json

    from rich.progress import Progress

    from student_station.learner import LearnerConfig
    from student_station.skill_file import save_skill
    from teleteach.learn import learn as learn_offline
    from teleteach.learn import read_recording

    try:
        cfg = load_config(LearnerConfig, config, "learner", set_ or ())
        t, x, f = read_recording(recording)
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("learning", total=1)

            def progress(done, total):
                bar.update(task, completed=done, total=total)

            skill, rep = learn_offline(t, x, f, cfg, progress=progress, source=str(recording))
    except TeleteachError as exc:
        raise _fail(exc) from None
    save_skill(out, skill, {"source": str(recording), **rep})
    if report is not None:
        report.write_text(json.dumps(rep, indent=2))
    Console().print(
        f"learned Ω = {rep['omega_learned']:.4f} rad/s (settled within 1% after "
        f"{rep['t_converged_s']:.1f} s); reproduction RMSE over the last two periods: motion "
        f"{1e3 * rep['motion_rmse_m']:.2f} mm, force {rep['force_rmse_n']:.3f} N; skill: {out}"
    )


@app.command()
def bench(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    quick: Annotated[bool, typer.Option(help="Shorter runs (a smoke test of the bench).")] = False,
    scenario: ScenarioOpt = None,
) -> None:
    """Benchmarks: tick costs and their breakdown, Zenoh round trip, deadline misses."""
    import json

    from rich.progress import Progress

    from teleteach.bench import bench_steps, run_bench

    scn_path = scenario or default_scenario_path()
    scn = load_scenario(scn_path)
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("bench", total=len(bench_steps(scn, scn_path, quick)))

        def step(name):
            progress.update(task, advance=1, description=name)

        result = run_bench(scn, scn_path, quick=quick, progress=step)
    if json_out:
        print(json.dumps(result, indent=2))
        return
    from teleteach.bench_report import print_bench

    print_bench(result, Console())


app.command("roll-eval")(roll_eval)
app.command()(certs)
app.command()(router)
app.command()(record)
app.command()(replay)


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
