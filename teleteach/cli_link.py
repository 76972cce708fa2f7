"""The link commands of ``teleteach``: ``router`` (a Zenoh router the stations reach as clients)."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Annotated

import typer

from common.config import load_toml
from common.errors import ConfigError, TeleteachError
from teleteach.cli_helpers import _fail, console
from teleteach.cli_options import ConfigOpt, ConnectOpt, ListenOpt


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
