"""The session's Rerun recording: the stream and its sink (:func:`open_stream`,
:func:`close_stream`), a standalone viewer server for two station processes
(:func:`start_server`), and the ``.rrd`` files: :func:`merge_recordings` joins the stations'
parts, the ``read_*`` helpers read a file back (for the tests)."""

from __future__ import annotations

import logging
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.parse
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from common.dashboard import APPLICATION_ID, ROLES, DashboardConfig, grpc_url, part_path
from common.dashboard_blueprint import blueprint
from common.errors import ConfigError, TeleteachError

_log = logging.getLogger("teleteach.dashboard")

# --------------------------------------------------------------------------------------------
# Streams


def viewer_executable() -> str | None:
    """The ``rerun`` binary shipped in the wheel (package ``rerun_cli``), else one on PATH."""
    try:
        import rerun_cli

        base = Path(rerun_cli.__file__).parent
        suffix = ".exe" if sys.platform.startswith("win") else ""
        app = base / "Rerun.app" / "Contents" / "MacOS" / "Rerun"
        for exe in (app, base / f"rerun{suffix}"):
            if exe.exists():
                return str(exe)
    except ImportError:
        pass
    return shutil.which("rerun")


def display_available() -> bool:
    """Whether a native viewer window can open (Linux: an X11 or Wayland display is set)."""
    if sys.platform.startswith("linux"):
        return any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))
    return True


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def open_stream(
    cfg: DashboardConfig,
    session: str,
    role: str | None = None,
    *,
    layout: rrb.Blueprint | None = None,
) -> rr.RecordingStream | None:
    """A recording stream (not the global one) for ``session``, its sink set by ``cfg.mode``
    and the blueprint sent, or None when off or when the viewer cannot be reached (a warning
    says why; a station never fails because of its dashboard). ``role`` is the station this
    process runs (``teacher``/``student``), or None when one process logs both."""
    if not cfg.enabled:
        return None
    if role is not None and role not in ROLES:
        raise ConfigError(f"rerun role must be one of {ROLES} or None, got {role!r}")
    if not session:
        raise ConfigError("rerun needs a non-empty session name (the recording id)")
    bp = layout if layout is not None else blueprint()
    kind = cfg.kind
    try:
        headless_viewer = False
        if kind == "spawn" and not display_available():
            if _port_free(cfg.grpc_port):
                _log.warning(
                    "--rerun spawn: no display (DISPLAY/WAYLAND_DISPLAY unset), so no viewer "
                    "can open; dashboard off. Use --rerun serve (web viewer) or save:PATH.rrd."
                )
                return None
            headless_viewer = True  # but a viewer/server already listens there: use it
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=session)
        if not _set_sink(rec, cfg, role, bp, headless_viewer):
            return None
        rec.send_recording_name(session)
        rec.send_blueprint(bp, make_active=True, make_default=True)
        return rec
    except Exception as e:  # the viewer side must never stop a station
        _log.warning("--rerun %s: could not open the dashboard (%s); dashboard off", cfg.mode, e)
        return None


def _set_sink(
    rec: rr.RecordingStream,
    cfg: DashboardConfig,
    role: str | None,
    bp: rrb.Blueprint,
    headless_viewer: bool,
) -> bool:
    """Point ``rec`` where ``cfg.mode`` says: the ``.rrd`` file (``save``), a spawned viewer or
    the one already on the port (``spawn``), a server in this process (``serve`` with its port
    free), else ``cfg.connect_url``. False if ``spawn`` finds no viewer executable."""
    kind = cfg.kind
    if kind == "save":
        path = cfg.path if role is None else part_path(cfg.path, role)
        path.parent.mkdir(parents=True, exist_ok=True)
        rec.set_sinks(rr.FileSink(str(path)))
    elif kind == "spawn" and headless_viewer:
        rec.connect_grpc(grpc_url(cfg.grpc_port), default_blueprint=bp)
    elif kind == "spawn":  # starts a viewer unless one listens on the port already
        exe = viewer_executable()
        if exe is None:
            _log.warning("--rerun spawn: no rerun viewer executable found; dashboard off")
            return False
        rr.spawn(port=cfg.grpc_port, recording=rec, executable_path=exe, hide_welcome_screen=True)
    elif kind == "serve" and cfg.url is None and _port_free(cfg.grpc_port):
        url = rec.serve_grpc(grpc_port=cfg.grpc_port, default_blueprint=bp)
        rr.serve_web_viewer(web_port=cfg.web_port, open_browser=False, connect_to=url)
        _log.warning(
            "Rerun: web viewer at http://127.0.0.1:%d/?url=%s (gRPC %s); it lives as long "
            "as this process",
            cfg.web_port,
            urllib.parse.quote(url, safe=""),
            url,
        )
    else:  # connect, or serve with the port taken (the other station serves) / url given
        rec.connect_grpc(cfg.connect_url, default_blueprint=bp)
    return True


def close_stream(stream: rr.RecordingStream | None, timeout_s: float = 5.0) -> None:
    """Flush a stream's sink (the .rrd file is complete afterwards) and disconnect it. Call once
    per stream, after every :class:`~common.dashboard_logger.StationLogger` on it was closed."""
    if stream is None:
        return
    try:
        stream.flush(timeout_sec=timeout_s)
    except Exception as e:
        _log.warning("Rerun: flushing the dashboard failed (%s); some data may be missing", e)
    try:
        stream.disconnect()
    except Exception as e:
        _log.warning("Rerun: disconnecting the dashboard failed (%s)", e)


@dataclass
class ViewerServer:
    """A standalone ``rerun --serve-web`` process: for two station processes, started by the
    parent so the viewer outlives either station (stations use ``connect:<url>``)."""

    process: subprocess.Popen
    url: str
    web_url: str

    def stop(self, timeout_s: float = 5.0) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def start_server(cfg: DashboardConfig, timeout_s: float = 10.0) -> ViewerServer:
    """Start the bundled ``rerun`` as a gRPC server plus web viewer on ``cfg``'s ports and wait
    until it listens. Raises :class:`TeleteachError` if it does not come up."""
    exe = viewer_executable()
    if exe is None:
        raise TeleteachError("rerun server: no rerun executable found (is rerun-sdk installed?)")
    # The binary itself, not ``python -m rerun_cli``: that wrapper runs it as a child, and
    # terminating the wrapper would leave the server running.
    cmd = [
        exe,
        "--serve-web",
        "--port",
        str(cfg.grpc_port),
        "--web-viewer-port",
        str(cfg.web_port),
    ]
    if not _port_free(cfg.grpc_port):
        raise TeleteachError(f"rerun server: port {cfg.grpc_port} is already in use")
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_quiet_env()
    )
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise TeleteachError(f"rerun server exited at once (code {proc.returncode}): {cmd}")
        try:
            with socket.create_connection(("127.0.0.1", cfg.grpc_port), timeout=0.2):
                url = grpc_url(cfg.grpc_port)
                web = f"http://127.0.0.1:{cfg.web_port}/?url={urllib.parse.quote(url, safe='')}"
                return ViewerServer(proc, url, web)
        except OSError:
            time.sleep(0.1)
    proc.terminate()
    proc.wait()
    raise TeleteachError(f"rerun server did not listen on port {cfg.grpc_port} in {timeout_s} s")


def _quiet_env() -> dict[str, str]:
    return {**os.environ, "RUST_LOG": os.environ.get("RUST_LOG", "warn")}


# --------------------------------------------------------------------------------------------
# Files


def merge_recordings(
    paths: Iterable[Path],
    out: Path,
    *,
    same_recording: bool = True,
    timeout_s: float = 120.0,
) -> Path:
    """Merge ``.rrd`` files (the stations' parts of one session) into ``out`` with the bundled
    ``rerun rrd merge``: chunks of the same recording id end up in one recording, the
    blueprints are kept. Files of different recording ids would stay separate recordings in
    ``out``, so with ``same_recording`` that is refused. Raises :class:`ConfigError` for a
    missing input or mixed recordings, :class:`TeleteachError` if the tool fails."""
    srcs = [Path(p) for p in paths]
    if not srcs:
        raise ConfigError("merge_recordings: no input files")
    for p in srcs:
        if not p.is_file():
            raise ConfigError(f"merge_recordings: {p} does not exist")
    if same_recording:
        ids = {rid for p in srcs for rid in read_recording_ids(p)}
        if len(ids) > 1:
            raise ConfigError(
                f"merge_recordings: the inputs belong to different recordings {sorted(ids)}; "
                "log every station with the same session name"
            )
    out = Path(out)
    if out.resolve() in {p.resolve() for p in srcs}:
        raise ConfigError(f"merge_recordings: the output {out} is also an input")
    out.parent.mkdir(parents=True, exist_ok=True)
    exe = viewer_executable()
    cli = [exe] if exe is not None else [sys.executable, "-m", "rerun_cli"]
    cmd = [*cli, "rrd", "merge", *map(str, srcs), "-o", str(out)]
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout_s, env=_quiet_env()
        )
    except (OSError, subprocess.TimeoutExpired) as e:
        raise TeleteachError(f"rerun rrd merge failed to run: {e}") from e
    if proc.returncode != 0 or not out.is_file():
        raise TeleteachError(
            f"rerun rrd merge {' '.join(map(str, srcs))} -o {out} failed "
            f"(exit {proc.returncode}): {proc.stderr.strip()[-2000:]}"
        )
    return out


def read_recording_ids(path: Path) -> list[tuple[str, str]]:
    """(application id, recording id) of each recording store in an ``.rrd`` file."""
    from rerun.chunk import RrdReader

    return [(e.application_id, e.recording_id) for e in RrdReader(str(path)).recordings()]


def read_entity_counts(path: Path, *, static: bool = False) -> dict[str, int]:
    """Entity path → rows logged (temporal rows; with ``static=True`` the static ones), read
    back with Rerun's own reader from the file's (first) recording."""
    from rerun.chunk import RrdReader

    counts: dict[str, int] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static != static:
            continue
        counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return counts


def read_blueprint_views(path: Path) -> dict[str, list[str]]:
    """View name → its contents queries, from the blueprint stores of an ``.rrd`` file (empty
    if it carries no blueprint). Blueprints are separate stores (kind ``blueprint``, same
    application id, their own recording id) next to the recording."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    names: dict[str, str] = {}
    queries: dict[str, list[str]] = {}
    for entry in reader.blueprints():
        for chunk in reader.stream(store=entry).to_chunks():
            batch = chunk.to_record_batch()
            cols = batch.schema.names
            if "ViewBlueprint:display_name" in cols:
                for row in batch.column("ViewBlueprint:display_name").to_pylist():
                    if row:
                        names[chunk.entity_path] = row[0]
            if "ViewContents:query" in cols:
                view = chunk.entity_path.rsplit("/ViewContents", 1)[0]
                for row in batch.column("ViewContents:query").to_pylist():
                    if row:
                        queries[view] = list(row)
    return {name: queries.get(view, []) for view, name in names.items()}
