"""What the ``teleteach`` commands share: options turned into checked configs, errors
reported, one station run in real time over Zenoh."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape

from common.config import load_config, load_toml
from common.errors import ConfigError, TeleteachError
from common.loop import LoopConfig

console = Console(stderr=True)


def _fail(exc: Exception) -> typer.Exit:
    # never wrapped (a long path must not split a field name), never read as markup
    console.print(f"[bold red]error:[/] {escape(str(exc))}", soft_wrap=True)
    return typer.Exit(code=2)


def _zenoh_config(config: Path | None, listen, connect, tls: str = "", mode: str | None = None):
    """The config file's ``[zenoh]`` table with the command line's endpoints (and ``tls``,
    ``mode``) in place of its own."""
    from common.zenoh_link import ZenohConfig

    data = dict(load_toml(config).get("zenoh", {})) if config else {}
    if mode is not None:
        data["mode"] = mode
    if tls:
        data["tls"] = tls
    if listen:
        data["listen"] = list(listen)
    if connect:
        data["connect"] = list(connect)
    try:
        return ZenohConfig.from_dict(data)
    except ValueError as exc:
        raise ConfigError(f"{config or 'command line'}: {exc}") from None


def _loop_config(config: Path | None) -> LoopConfig:
    return load_config(LoopConfig, config, "loop")


def _run_station(
    role: str, build, session, config, connect, listen, duration, out, wait_peer, rerun="off",
    tls="", profile: str | None = None,
):  # fmt: skip
    from common.zenoh_link import ZenohTransport
    from teleteach.runtime import (
        RunLimits,
        StopFlag,
        close_dashboard,
        open_dashboard,
        run_realtime,
        write_station_outputs,
    )

    zcfg = _zenoh_config(config, listen, connect, tls)  # checked before anything starts
    logging.basicConfig(level=logging.INFO, format=f"{role}: %(message)s", stream=sys.stderr)
    stop = StopFlag()
    stop.install()
    loop_cfg = _loop_config(config)
    dash_cfg = _dashboard(rerun, config)
    transport = ZenohTransport(role, session, zcfg)
    # the dashboard worker starts before the loop (its process does the Rerun work)
    worker, loggers = open_dashboard(dash_cfg, session, role, 1.0 / loop_cfg.rate_hz, profile)
    try:
        station, default_duration = build(transport, loggers.get(role))
        limits = RunLimits(duration if duration is not None else default_duration, wait_peer)
        summary = run_realtime(station, loop_cfg, limits, stop)
        if out is not None:
            path = write_station_outputs(station, summary, out)
            console.print(f"{role}: wrote {path}")
    finally:
        close_dashboard(worker, loggers)
        transport.close()
    if not summary["peer_seen"]:
        raise TeleteachError(f"{role}: stopped before any peer appeared")


def _tdpa_sets(tdpa: str | None) -> list[str]:
    """--tdpa on|off as a config override of both stations (None: as configured)."""
    if tdpa is None:
        return []
    if tdpa not in ("on", "off"):
        raise ConfigError(f"--tdpa must be on or off, got {tdpa!r}")
    return [f"tdpa.enabled={'true' if tdpa == 'on' else 'false'}"]


def _impairment(netem: str | None, role: str, seed: int):
    from netem.profile import parse_profile
    from teleteach.runtime import incoming_impairment

    return incoming_impairment(parse_profile(netem), role, seed) if netem else None


def _dashboard(mode: str, config: Path | None = None):
    """--rerun with the rates and ports of the config file's [dashboard] table, if any."""
    import dataclasses

    from common.dashboard import DashboardConfig, parse_mode

    parse_mode(mode)  # the mode's own error first
    cfg = load_config(DashboardConfig, config, "dashboard")
    return dataclasses.replace(cfg, mode=mode.strip())
