"""The options the ``teleteach`` commands share: their types and help texts."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

SessionOpt = Annotated[str, typer.Option(help="Session name: namespaces the Zenoh keys.")]
ConfigOpt = Annotated[
    Path | None,
    typer.Option(
        help="TOML file with \\[student], \\[teacher], \\[loop], \\[zenoh], \\[dashboard] tables."
    ),
]
ConnectOpt = Annotated[
    list[str] | None, typer.Option(help="Zenoh endpoint to connect to, e.g. tcp/10.0.0.2:7447.")
]
ListenOpt = Annotated[
    list[str] | None, typer.Option(help="Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447.")
]
DurationOpt = Annotated[
    float | None,
    typer.Option(help="Seconds of teleoperation, counted from when the peer appears."),
]
OutOpt = Annotated[Path | None, typer.Option(help="Folder for <role>.json and <role>_trace.npz.")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a config field, e.g. --set teleop.k_n_m=1500."),
]
WaitOpt = Annotated[float, typer.Option(help="Give up if the peer has not appeared by then (s).")]
ScenarioOpt = Annotated[
    Path | None, typer.Option(help="Scenario TOML (default: the paper's five skills).")
]

NetemOpt = Annotated[
    str | None,
    typer.Option(
        help="Impairment of the link, tc-netem style: 'delay=50ms,jitter=10ms,loss=5%,burst=3',"
        " 'A | B' for teacher→student | student→teacher, or a .toml file. A station impairs"
        " the direction it receives."
    ),
]
NetemSeedOpt = Annotated[int, typer.Option(help="Seed of the impairment (unless it has seed=).")]
TdpaOpt = Annotated[
    str | None,
    typer.Option(help="Time-domain passivity controllers on the channel: on or off."),
]

RerunOpt = Annotated[
    str,
    typer.Option(
        "--rerun",
        help="Live dashboard: spawn (a viewer), serve (web viewer), connect[:URL], "
        "save:PATH.rrd, or off.",
    ),
]

SkillOpt = Annotated[
    Path | None,
    typer.Option(help="Start from this saved skill file and run it autonomously (η = 1)."),
]
SkillsDirOpt = Annotated[
    Path | None,
    typer.Option(help="Skill library folder: each skill the student reaches autonomy with."),
]

TlsOpt = Annotated[
    str,
    typer.Option(
        "--tls",
        help="Folder made by 'teleteach certs': mutual TLS (tls/ endpoints only), access by "
        "certificate name, session.key for the frames' HMAC.",
    ),
]

ResumeOpt = Annotated[
    bool,
    typer.Option(help="Start from the last skill saved in --skills (after a crash or a stop)."),
]
