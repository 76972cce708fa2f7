"""The rolling commands of ``teleteach`` (P2's dough): ``roll-eval``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from common.errors import TeleteachError
from teleteach.cli_helpers import _fail


def roll_eval(
    skill: Annotated[
        list[Path], typer.Option("--skill", help="Compliant skill file (repeat for more).")
    ],
    yield_pa: Annotated[
        list[float], typer.Option("--yield-pa", help="Dough yield stress σ_y, Pa (repeat).")
    ],
    out: Annotated[Path, typer.Option(help="Folder for results.json.")] = Path("runs/roll-eval"),
    scenario: Annotated[
        Path | None, typer.Option(help="Rolling scenario: stroke, pin, criteria, doughs.")
    ] = None,
    dough: Annotated[
        str | None, typer.Option(help="The scenario's dough to vary (default: its first).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Sensor-noise seed.")] = 0,
) -> None:
    """Play library skills on doughs of the given yield stresses, in process (no teacher)."""
    from common.rolling_scenario import load_rolling_scenario
    from common.scenario import bundled_scenario
    from student_station.rolling.skill_file import load_compliant
    from teleteach.rolling_eval import roll_eval as run_eval
    from teleteach.rolling_eval import write_results

    try:
        scn = load_rolling_scenario(scenario or bundled_scenario("dough.toml"))
        skills = [(str(p), load_compliant(p)[0]) for p in skill]
        evals = run_eval(scn, skills, list(yield_pa), dough, seed)
    except TeleteachError as exc:
        raise _fail(exc) from None
    path = write_results(out, scn, evals)
    con = Console()
    for e in evals:
        verdict = "success" if e["success"] else ("stuck" if e["stuck"] else "not finished")
        if not e["stuck"] and e["finished"] and not e["success"]:
            verdict = "f_y too high"
        con.print(
            f"{Path(e['skill']).name}  σ_y {e['yield_pa']:7.0f} Pa  "
            f"f_y max {e['fy_max_n']:5.2f} N  f_z {e['fz_mean_n']:6.2f} N  "
            f"thinner {100 * e['thinning']:4.1f}%  {verdict}",
            soft_wrap=True,
        )
    con.print(f"results: {path}")


def rolling_scenario_or_none(path: Path | None):
    """The rolling scenario at ``path``, or None if there is none or it is a periodic one."""
    if path is None:
        return None
    from common.rolling_scenario import load_any_scenario
    from common.rolling_spec import RollingScenario

    scn = load_any_scenario(path)
    return scn if isinstance(scn, RollingScenario) else None


def run_rolling_station(role: str, scn, args: dict) -> None:
    """``teleteach student|teacher`` on a rolling scenario: the rolling station of ``role`` in
    real time over Zenoh until the scenario is done (``args``: the command's options)."""
    from common.config import load_config
    from student_station.rolling.config import RollingStudentConfig
    from student_station.rolling.station import RollingStudentStation
    from teacher_station.config import TeacherConfig
    from teacher_station.rolling.station import RollingTeacherStation
    from teleteach.cli_helpers import _impairment, _run_station
    from teleteach.rolling_run import DASHBOARD_PROFILE

    sets = list(args.get("set_") or ())
    impairment = _impairment(args.get("netem"), role, args.get("netem_seed", 0))
    if role == "student":
        cfg = load_config(RollingStudentConfig, args["config"], "rolling_student", sets)
        if args.get("skills") is not None:
            cfg = dataclasses.replace(cfg, skills_dir=str(args["skills"]), learn_in_background=True)

        def build(transport, dashboard):
            st = RollingStudentStation(cfg, scn, transport, impairment, dashboard=dashboard)
            return st, 3600.0

    else:
        cfg = load_config(TeacherConfig, args["config"], "teacher", sets)

        def build(transport, dashboard):
            st = RollingTeacherStation(
                cfg, scn, transport, impairment=impairment, dashboard=dashboard
            )
            return st, 3600.0

    _run_station(
        role, build, args["session"], args["config"], args["connect"], args["listen"],
        args["duration"], args["out"], args["wait_peer"], args.get("rerun") or "off",
        args.get("tls", ""), DASHBOARD_PROFILE,
    )  # fmt: skip


def rolling_demo(scn, scn_path: Path, args: dict) -> None:
    """``teleteach demo`` on a rolling scenario: two processes over Zenoh on loopback."""
    import time
    import uuid

    from common.netutil import free_tcp_port, loopback_endpoint
    from netem.profile import parse_profile
    from teleteach.cli_helpers import _dashboard, console
    from teleteach.rolling_demo import print_rolling, run_rolling_demo

    session = args.get("session") or f"demo-{uuid.uuid4().hex[:8]}"
    out = args.get("out") or Path("runs") / time.strftime(f"dough-%Y%m%d-%H%M%S-{session[-4:]}")
    tls = args.get("tls", "")
    endpoint = args.get("listen") or loopback_endpoint(free_tcp_port(), "tls" if tls else "tcp")
    profile = parse_profile(args["netem"]) if args.get("netem") else None
    rerun = args.get("rerun") or f"save:{out / 'dashboard.rrd'}"  # as the periodic demo
    _dashboard(rerun, args.get("config"))  # validates
    results = run_rolling_demo(
        scn_path, scn, session, endpoint, out, args.get("config"), console, args.get("seed", 0),
        profile, rerun, tls,
    )  # fmt: skip
    print_rolling(results, Console())
    Console().print(f"results: {out / 'results.json'}")
    if results.get("dashboard"):
        Console().print(
            f"dashboard: {results['dashboard']} (watch it: uv run rerun {results['dashboard']})"
        )


def rolling_experiment(scn, scn_path: Path, args: dict) -> None:
    """``teleteach experiment`` on a rolling scenario: in process per seed, or over Zenoh."""
    from common.config import load_config
    from netem.profile import parse_profile
    from student_station.rolling.config import RollingStudentConfig
    from teacher_station.config import TeacherConfig
    from teleteach.cli_helpers import console
    from teleteach.rolling_demo import print_rolling, run_rolling_demo, run_rolling_experiment

    out = Path(args["out"])
    save = args.get("rerun") == "save"  # each run's dashboard.rrd beside its results.json
    netems = list(args.get("netem") or ())
    profile = parse_profile(netems[0]) if netems else None
    if args["transport"] == "zenoh":
        from common.netutil import free_tcp_port, loopback_endpoint

        all_results = []
        tls = args.get("tls", "")
        for k in range(args["seeds"]):
            endpoint = loopback_endpoint(free_tcp_port(), "tls" if tls else "tcp")
            all_results.append(
                run_rolling_demo(
                    scn_path,
                    scn,
                    f"exp-{k}",
                    endpoint,
                    out / f"zenoh-seed{k}",
                    args.get("config"),
                    console,
                    k,
                    profile,
                    f"save:{out / f'zenoh-seed{k}' / 'dashboard.rrd'}" if save else "off",
                    tls,
                )  # fmt: skip
            )
    else:
        s_cfg = load_config(
            RollingStudentConfig,
            args.get("config"),
            "rolling_student",
            args.get("set_student") or (),
        )
        t_cfg = load_config(
            TeacherConfig, args.get("config"), "teacher", args.get("set_teacher") or ()
        )
        all_results = run_rolling_experiment(
            scn, out, args["seeds"], t_cfg, s_cfg, profile, rerun=save
        )
    for results in all_results:
        print_rolling(results, Console())
    Console().print(f"results: {out}/<run>/results.json")
