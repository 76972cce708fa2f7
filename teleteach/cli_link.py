"""The link's commands of ``teleteach`` (registered on its app by ``teleteach/cli.py``):
``certs``, a session's PKI for ``--tls``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from common.errors import ConfigError, TeleteachError
from teleteach.cli_helpers import _fail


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
