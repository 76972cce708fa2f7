"""``teleteach demo``: both stations as two processes over Zenoh on loopback."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from common.errors import StationError
from common.netutil import free_tcp_port, loopback_endpoint
from common.scenario import Scenario
from common.skill_metrics import SUMMARY_HEADER, summary_rows
from netem.profile import NetemProfile
from teleteach.results import build_results, netem_entry, skills_from_trace

_POLL_S = 0.2


def station_command(
    role: str,
    session: str,
    endpoint: str,
    duration: float,
    out: Path,
    scenario: Path | None = None,
    config: Path | None = None,
    sets: list[str] | tuple[str, ...] = (),
    extra: list[str] | tuple[str, ...] = (),
) -> list[str]:
    flag = "--listen" if role == "student" else "--connect"
    cmd = [
        sys.executable,
        "-m",
        "teleteach",
        role,
        "--session",
        session,
        flag,
        endpoint,
        "--duration",
        f"{duration}",
        "--out",
        str(out),
    ]
    if scenario is not None:
        cmd += ["--scenario", str(scenario)]
    if config is not None:
        cmd += ["--config", str(config)]
    for item in sets:
        cmd += ["--set", item]
    return cmd + list(extra)


def tls_arguments(tls: str) -> list[str]:
    """A station's ``--tls`` arguments (none without a folder)."""
    return ["--tls", str(tls)] if tls else []


def profile_argument(profile: NetemProfile) -> str:
    """The ``--netem`` argument that gives a station ``profile`` (both directions spelt out)."""
    return f"{profile.to_student.to_spec()} | {profile.to_teacher.to_spec()}"


def _tail(path: Path, lines: int = 8) -> str:
    text = path.read_text(errors="replace").strip().splitlines() if path.exists() else []
    return "\n".join(text[-lines:]) or "(no output)"


def run_demo(
    scenario_path: Path,
    scenario: Scenario,
    session: str,
    listen: str | None,
    duration: float | None,
    out: Path,
    config: Path | None,
    console: Console,
    seed: int = 0,
    student_sets: list[str] | tuple[str, ...] = (),
    teacher_sets: list[str] | tuple[str, ...] = (),
    progress: bool = True,
    netem: NetemProfile | None = None,
    tdpa: bool | None = None,
    rerun: str = "off",
    tls: str = "",
) -> dict:
    """Start both stations, wait for both, merge their reports into ``out/results.json``.

    The student saves the skills it reaches autonomy with in ``out/skills``; ``seed`` seeds its
    sensor noise and the impairment (``netem``: each station impairs the direction it
    receives); ``tdpa`` switches the passivity controllers of both (None: as configured);
    ``rerun`` is the dashboard mode of both (with ``save:PATH``, each station writes its part
    and they are merged into PATH, one recording); ``tls``: the stations' ``--tls`` folder
    (the default endpoint is then ``tls/``)."""
    out.mkdir(parents=True, exist_ok=True)
    compile_kernels(console)
    endpoint = listen or loopback_endpoint(free_tcp_port(), "tls" if tls else "tcp")
    duration = scenario.duration_s if duration is None else duration
    procs: dict[str, subprocess.Popen] = {}
    logs = {role: out / f"{role}.log" for role in ("student", "teacher")}
    t0 = time.monotonic()
    console.print(f"demo: session {session}, student listens on {endpoint}, {duration:g} s")
    sets = _station_sets(seed, student_sets, teacher_sets, tdpa)
    server = _start_viewer(rerun, console)  # serve: one viewer for both station processes
    station_rerun = f"connect:{server.url}" if server is not None else rerun
    extra = _station_extra(out, netem, seed, station_rerun, tls)
    try:
        for role in ("student", "teacher"):
            cmd = station_command(
                role, session, endpoint, duration, out, scenario_path, config, sets[role],
                extra[role],
            )  # fmt: skip
            procs[role] = _start_station(cmd, logs[role])
        _wait(procs, logs, console, duration if progress else None)
    finally:
        _stop(procs, server, console)
    wall = time.monotonic() - t0
    results = _demo_results(scenario, seed, out, wall, netem)
    dashboard = _merge_dashboard(rerun)
    if dashboard is not None:
        results["dashboard"] = str(dashboard)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    return results


def _station_sets(
    seed: int,
    student_sets: list[str] | tuple[str, ...],
    teacher_sets: list[str] | tuple[str, ...],
    tdpa: bool | None,
) -> dict[str, list[str]]:
    """Each station's ``--set`` items: the student's sensor seed, the TDPA switch, the caller's."""
    sets = {
        "student": [f"sensing.seed={seed}", *student_sets],
        "teacher": list(teacher_sets),
    }
    if tdpa is not None:
        for role in sets:
            sets[role].append(f"tdpa.enabled={'true' if tdpa else 'false'}")
    return sets


def _station_extra(
    out: Path, netem: NetemProfile | None, seed: int, station_rerun: str, tls: str = ""
) -> dict[str, list[str]]:
    """Each station's further arguments: the skill library, the impairment, the dashboard,
    the ``--tls`` folder."""
    # the student names the skills it saves after the scenario the teacher runs
    extra = {"student": ["--skills", str(out / "skills")], "teacher": []}
    if netem is not None and not netem.is_null:
        for role in extra:
            extra[role] += ["--netem", profile_argument(netem), "--netem-seed", str(seed)]
    for role in extra:
        extra[role] += ["--rerun", station_rerun, *tls_arguments(tls)]
    return extra


def _start_station(cmd: list[str], log_path: Path) -> subprocess.Popen:
    """A station's process, its output (stdout and stderr) written to ``log_path``."""
    with log_path.open("w") as log:
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)


def _stop(procs: dict[str, subprocess.Popen], server, console: Console) -> None:
    """Stop the web viewer (if any) and the stations still running (killed after 10 s)."""
    if server is not None:
        console.print(f"demo: the web viewer stops with the demo ({server.web_url})")
        server.stop()
    for p in procs.values():
        if p.poll() is None:
            p.terminate()
    for p in procs.values():
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def _demo_results(
    scenario: Scenario, seed: int, out: Path, wall: float, netem: NetemProfile | None
) -> dict:
    """``results.json`` from the reports and traces the two stations wrote in ``out``."""
    reports = {r: json.loads((out / f"{r}.json").read_text()) for r in ("teacher", "student")}
    trace = dict(np.load(out / "student_trace.npz"))
    skills = skills_from_trace(scenario, trace, reports["teacher"]["scenario_t0_clock"])
    return build_results(
        scenario,
        "zenoh",
        seed,
        reports["teacher"],
        reports["student"],
        wall,
        netem=netem_entry(netem),
        skills=skills,
        traces=(dict(np.load(out / "teacher_trace.npz")), trace),
    )


def compile_kernels(console: Console) -> None:
    """Load (the first time in an environment: compile) the control kernels here, before the
    stations start, so that two station processes do not compile them at once."""
    from common.jit import cache_is_empty

    if cache_is_empty():
        console.print("demo: compiling the control kernels (once per environment, ~30 s)")
    import teleteach.runtime  # noqa: F401  (imports every module with kernels)


def _start_viewer(rerun: str, console: Console):
    """With ``serve``, a web viewer and gRPC server in their own process (a station's would
    die with it); the stations connect to it. None otherwise."""
    from common.dashboard import parse_mode
    from common.dashboard_recording import start_server

    cfg = parse_mode(rerun)
    if cfg.kind != "serve":
        return None
    server = start_server(cfg)
    console.print(f"demo: dashboard at {server.web_url}")
    return server


def _merge_dashboard(rerun: str) -> Path | None:
    """With ``save:PATH``, merge the two stations' parts into PATH (one recording)."""
    from common.dashboard import parse_mode, part_path

    cfg = parse_mode(rerun)
    if cfg.kind != "save":
        return None
    from common.dashboard_recording import merge_recordings

    parts = [part_path(cfg.path, role) for role in ("teacher", "student")]
    parts = [p for p in parts if p.is_file()]
    if not parts:
        return None
    merge_recordings(parts, cfg.path)
    for p in parts:
        p.unlink()
    return cfg.path


def _wait(
    procs: dict[str, subprocess.Popen],
    logs: dict[str, Path],
    console: Console,
    duration: float | None = None,
) -> None:
    """Until both exit; a station that fails stops the other and raises with its reason.
    With ``duration``, a progress bar of the run's wall time."""
    pending = dict(procs)
    with Progress(console=console, transient=True, disable=duration is None) as bar:
        task = bar.add_task("both stations running", total=duration or 1.0)
        t0 = time.monotonic()
        while pending:
            for role, proc in list(pending.items()):
                code = proc.poll()
                if code is None:
                    continue
                del pending[role]
                if code != 0:
                    for other in pending.values():
                        other.terminate()
                    raise StationError(
                        f"the {role} station exited with code {code}:\n{_tail(logs[role])}"
                    )
            bar.update(task, completed=min(time.monotonic() - t0, duration or 1.0))
            time.sleep(_POLL_S)


def print_skills(results: dict, console: Console) -> None:
    """The per-skill table: learned, cycles to learn, Ω, hands-off errors."""
    table = Table(title=f"skills: {results['scenario']} over {results['transport']}")
    for name in SUMMARY_HEADER:
        table.add_column(name, justify="left" if name == "skill" else "right")
    for row in summary_rows(results["skills"]):
        table.add_row(*row)
    console.print(table)


def print_summary(results: dict, console: Console) -> None:
    print_skills(results, console)
    net, loop, tele = results["network"], results["loop"], results["teleop"]
    table = Table(title=f"teleteach {results['scenario']} over {results['transport']}")
    table.add_column("figure")
    table.add_column("value", justify="right")

    def fmt(v, unit="", scale=1.0, digits=2):
        return "—" if v is None else f"{v * scale:.{digits}f}{unit}"

    table.add_row("SR–TR x-y tracking RMSE", fmt(tele["xy_rmse_m"], " mm", 1e3))
    table.add_row("SR force vs operator RMSE", fmt(tele["force_rmse_n"], " N"))
    table.add_row("messages sent / received", f"{net['sent']} / {net['received']}")
    table.add_row(
        "lost / rejected / dup / late",
        f"{net['lost']} / {net['rejected']} / {net['duplicates']} / {net['late']}",
    )
    table.add_row(
        "frames auth failed / replayed", f"{net.get('auth_failed', 0)} / {net.get('replayed', 0)}"
    )
    table.add_row(
        "one-way delay mean / p99",
        f"{fmt(net['mean_delay_ms'], ' ms')} / {fmt(net['p99_delay_ms'], ' ms')}",
    )
    for role in ("teacher", "student"):
        st = loop[role]
        table.add_row(
            f"{role} ticks / on time / skipped",
            f"{st['ticks']} / {100 * st['on_time_fraction']:.1f}% / {st['skipped']}",
        )
        table.add_row(
            f"{role} tick p99 / max lag / max stall",
            f"{st['p99_tick_ms']:.3f} / {st['max_lag_ms']:.1f} / {st['max_stall_ms']:.1f} ms",
        )
    table.add_row("diverged", str(results["passivity"]["diverged"]))
    table.add_row("wall / simulated", f"{results['wall_s']:.1f} s / {results['sim_s']:.1f} s")
    console.print(table)
