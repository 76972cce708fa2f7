"""The link's commands of ``teleteach`` (registered on its app by ``teleteach/cli.py``):
``certs`` (a session's PKI for ``--tls``), ``router`` (a Zenoh router the stations reach as
clients), ``record`` (the link into an MCAP file) and ``replay`` (a recording's teacher stream
into an in-process student)."""

from __future__ import annotations

import logging
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from common.errors import ConfigError, TeleteachError
from teleteach.cli_helpers import _fail, _zenoh_config, console
from teleteach.cli_options import (
    ConfigOpt,
    ConnectOpt,
    ListenOpt,
    ScenarioOpt,
    SessionOpt,
    SetOpt,
    TlsOpt,
)


def certs(
    out: Annotated[Path, typer.Option(help="Folder for the CA, the role certificates and keys.")],
    host: Annotated[
        list[str] | None,
        typer.Option(
            help="Extra DNS name or IP address in every certificate, e.g. the student "
            "machine's address the teacher dials (repeat for more)."
        ),
    ] = None,
    days: Annotated[int, typer.Option(help="Validity of the certificates, days.")] = 30,
    force: Annotated[bool, typer.Option(help="Overwrite the files of an existing --out.")] = False,
) -> None:
    """Make a session's PKI for --tls: ca.pem, <role>.pem/.key, session.key (keys mode 0600)."""
    from common.pki import PkiConfig, write_pki

    try:
        try:
            cfg = PkiConfig(hosts=tuple(host or ()), days=days)
        except ValueError as exc:
            raise ConfigError(f"command line: {exc}") from None
        files = write_pki(out, cfg, force=force)
    except TeleteachError as exc:
        raise _fail(exc) from None
    con = Console()
    for path in files:
        con.print(f"wrote {path}", soft_wrap=True)
    con.print(
        "copy ca.pem, session.key and the role's .pem/.key to each machine; "
        "keep ca.key off the stations",
        soft_wrap=True,
    )


def router(
    listen: ListenOpt = None,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    duration: Annotated[
        float | None, typer.Option(help="Stop after this many seconds (default: until Ctrl-C).")
    ] = None,
    tls: TlsOpt = "",
    session: Annotated[
        str | None, typer.Option(help="With --tls: the session whose keys the router relays.")
    ] = None,
) -> None:
    """Run a Zenoh router. Stations reach it in client mode (zenoh mode "client", connect
    = the router's endpoint); it routes both stations' keys and tokens between them."""
    from common.zenoh_link import open_session

    try:
        cfg = _zenoh_config(config, listen, connect, tls, mode="router")
        if not cfg.listen:
            raise ConfigError("router: give --listen ENDPOINT (where the stations connect)")
        if tls and not session:
            raise ConfigError("router: --tls needs --session (its access control names the keys)")
        stop = threading.Event()  # set by SIGTERM/SIGINT
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: stop.set())
        zsession = open_session(cfg, role="router", session=session)
    except TeleteachError as exc:
        raise _fail(exc) from None
    console.print(f"router: listening on {', '.join(cfg.listen)} (lease {cfg.lease_ms} ms)")
    end = time.monotonic() + duration if duration is not None else float("inf")
    try:
        while not stop.wait(0.05) and time.monotonic() < end:
            pass
    finally:
        zsession.close()
    console.print("router: stopped")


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
    tls: TlsOpt = "",
) -> None:
    """Record both stations' messages, with their receive times, into an MCAP file.

    Connects to --connect (a station or a router) and stops on Ctrl-C, SIGTERM or after
    --duration, finishing the file."""
    from common.netutil import free_tcp_port, loopback_endpoint
    from teleteach.record import RecordConfig, Recorder, recorder_zenoh
    from teleteach.runtime import StopFlag

    logging.basicConfig(level=logging.INFO, format="record: %(message)s", stream=sys.stderr)
    try:
        base = _zenoh_config(config, None, connect, tls)
        if not base.connect:
            raise ConfigError("record: give --connect ENDPOINT (a station's or a router's)")
        try:
            cfg = RecordConfig(session, duration)
        except ValueError as exc:
            raise ConfigError(f"command line: {exc}") from None
        default = loopback_endpoint(free_tcp_port())  # tcp/127.0.0.1:<port>
        listen = tuple(listen or ((default.replace("tcp/", "tls/", 1) if tls else default),))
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
    tls: Annotated[
        str, typer.Option("--tls", help="The live session's --tls folder (its session.key).")
    ] = "",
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
        key = None
        if tls:
            from common.pki import read_session_key

            key = read_session_key(Path(tls))
        results = run_replay(recording, out, scn, cfg, seed, session_key=key)
    except TeleteachError as exc:
        raise _fail(exc) from None
    print_skills(results, Console())
    Console().print(f"results: {out / 'results.json'}")


if __name__ == "__main__":  # the router alone, without the stations' imports (starts in ~1 s)
    typer.run(router)
