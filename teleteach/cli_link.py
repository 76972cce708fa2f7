"""The link's commands of ``teleteach`` (registered on its app by ``teleteach/cli.py``):
``certs`` (a session's PKI for ``--tls``) and ``router`` (a Zenoh router the stations reach as
clients)."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from common.config import load_toml
from common.errors import ConfigError, TeleteachError
from teleteach.cli_helpers import _fail, console
from teleteach.cli_options import ConfigOpt, ConnectOpt, ListenOpt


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


def router_config(config: Path | None, listen: list[str] | None, connect: list[str] | None):
    """The router's ZenohConfig: the file's ``[zenoh]`` table in router mode, endpoints given
    on the command line replacing the file's."""
    from common.zenoh_link import ZenohConfig

    data = dict(load_toml(config).get("zenoh", {})) if config else {}
    data["mode"] = "router"
    if listen:
        data["listen"] = list(listen)
    if connect:
        data["connect"] = list(connect)
    try:
        return ZenohConfig.from_dict(data)
    except ValueError as exc:
        raise ConfigError(f"{config or 'command line'}: {exc}") from None


def router(
    listen: ListenOpt = None,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    duration: Annotated[
        float | None, typer.Option(help="Stop after this many seconds (default: until Ctrl-C).")
    ] = None,
) -> None:
    """Run a Zenoh router. Stations reach it in client mode (zenoh mode "client", connect
    = the router's endpoint); it routes both stations' keys and tokens between them."""
    from common.zenoh_link import open_session

    try:
        cfg = router_config(config, listen, connect)
        if not cfg.listen:
            raise ConfigError("router: give --listen ENDPOINT (where the stations connect)")
        stop = threading.Event()  # set by SIGTERM/SIGINT
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: stop.set())
        session = open_session(cfg)
    except TeleteachError as exc:
        raise _fail(exc) from None
    console.print(f"router: listening on {', '.join(cfg.listen)} (lease {cfg.lease_ms} ms)")
    end = time.monotonic() + duration if duration is not None else float("inf")
    try:
        while not stop.wait(0.05) and time.monotonic() < end:
            pass
    finally:
        session.close()
    console.print("router: stopped")


if __name__ == "__main__":  # the router alone, without the stations' imports (starts in ~1 s)
    typer.run(router)
