"""The link's commands of ``teleteach``: ``record`` (the link into an MCAP file) and ``replay``
(a recording's teacher stream into an in-process student). Registered on ``cli.app``."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from common.errors import ConfigError, TeleteachError
from teleteach.cli import app
from teleteach.cli_helpers import _fail, _zenoh_config, console
from teleteach.cli_options import ConfigOpt, ConnectOpt, ScenarioOpt, SessionOpt, SetOpt

RecordOutOpt = Annotated[Path, typer.Option("--out", help="MCAP file to write.")]
RecordDurationOpt = Annotated[
    float | None, typer.Option(help="Stop after this many seconds (default: on SIGINT/SIGTERM).")
]


def record(
    out: RecordOutOpt,
    session: SessionOpt = "teleteach",
    connect: ConnectOpt = None,
    listen: Annotated[
        list[str] | None,
        typer.Option(
            help="Endpoint the stations reach the recorder on (peer mode; default: "
            "tcp/127.0.0.1:<free port>)."
        ),
    ] = None,
    config: ConfigOpt = None,
    duration: RecordDurationOpt = None,
) -> None:
    """Record both stations' messages, with their receive times, into an MCAP file.

    Connects to --connect (a station or a router) and stops on Ctrl-C, SIGTERM or after
    --duration, finishing the file."""
    from common.netutil import free_tcp_port, loopback_endpoint
    from teleteach.record import RecordConfig, Recorder, recorder_zenoh
    from teleteach.runtime import StopFlag

    logging.basicConfig(level=logging.INFO, format="record: %(message)s", stream=sys.stderr)
    try:
        base = _zenoh_config(config, None, connect)
        if not base.connect:
            raise ConfigError("record: give --connect ENDPOINT (a station's or a router's)")
        try:
            cfg = RecordConfig(session, duration)
        except ValueError as exc:
            raise ConfigError(f"command line: {exc}") from None
        listen = tuple(listen or (loopback_endpoint(free_tcp_port()),))
        zcfg = recorder_zenoh(base, listen)
        stop = StopFlag()
        stop.install()
        recorder = Recorder(cfg, zcfg, out)
        console.print(f"record: waiting for {', '.join(zcfg.connect)}")
        names = {"recording": f"recording session {session} into {out}"}
        summary = recorder.run(
            lambda: bool(stop), lambda event: console.print(f"record: {names.get(event, event)}")
        )
    except TeleteachError as exc:
        raise _fail(exc) from None
    counts = summary["messages"]
    console.print(
        f"record: wrote {out}: {counts['teacher']} teacher and {counts['student']} student "
        f"messages, {summary['bytes'] / 1e6:.2f} MB, {summary['dropped']} dropped, "
        f"{summary['cpu_s']:.1f} s CPU over {summary['wall_s']:.1f} s"
    )


def replay(
    recording: Annotated[Path, typer.Argument(help="MCAP file written by teleteach record.")],
    out: Annotated[Path, typer.Option(help="Folder for results.json.")] = Path("runs/replay"),
    scenario: ScenarioOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    seed: Annotated[int, typer.Option(help="Seed of the student's sensor noise.")] = 0,
) -> None:
    """Replay a recording's teacher stream into an in-process student: results.json.

    The student is paced by the recorded receive times on simulated time. Periodic scenarios
    only."""
    from common.config import load_config
    from common.scenario import default_scenario_path, load_scenario
    from student_station.config import StudentConfig
    from teleteach.cli_rolling import rolling_scenario_or_none
    from teleteach.demo import print_skills
    from teleteach.replay import replay as run_replay

    try:
        scn_path = scenario or default_scenario_path()
        if rolling_scenario_or_none(scn_path) is not None:
            raise ConfigError(f"{scn_path}: replay supports periodic scenarios only")
        scn = load_scenario(scn_path)
        cfg = load_config(StudentConfig, config, "student", set_ or ())
        results = run_replay(recording, out, scn, cfg, seed)
    except TeleteachError as exc:
        raise _fail(exc) from None
    print_skills(results, Console())
    Console().print(f"results: {out / 'results.json'}")


app.command("record")(record)
app.command("replay")(replay)
