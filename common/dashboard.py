"""Live dashboard in Rerun: both stations in one recording, side by side (``--rerun``).

Modes (:func:`parse_mode`): ``off``, ``spawn`` (a native viewer; needs a display), ``serve`` (a
gRPC server and a web viewer in this process, or, if the port is taken or ``url`` is set, a
connection to the one that is there), ``connect[:URL]`` (to a viewer/server already running, e.g.
one :func:`start_server` started for two station processes), ``save:PATH.rrd``.

One recording: application id ``teleteach``, recording id = the session name, so two processes
logging with the same session land in the same recording. Each station logs under its own root
(``/teacher/...``, ``/student/...``); the shared world (table) is under ``/world``. In ``save`` mode
a station process that knows its role writes ``PATH.<role>.rrd`` (:func:`part_path`), and
:func:`merge_recordings` joins the parts into ``PATH`` (``rerun rrd merge``, bundled with the
wheel). A single process logging both stations (lockstep) passes ``role=None`` and writes
``PATH`` directly.

Cost in the control loop: :class:`StationLogger` is called only at the decimated rates
(:meth:`StationLogger.due_scalar`, :meth:`StationLogger.due_spatial`; ~1 µs a call), buffers rows
in preallocated arrays, and every ``batch_s`` of samples seals them into a few send units (one
Arrow record batch for up to 8 scalar entities, one for the arm and its force arrow), sent with
``rr.send_record_batch`` at most one per logging call (~0.2-0.3 ms each on a 2-vCPU VM), never
one ``rr.log`` per tick. A failure of the viewer side is reported once, never raised into the
station.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.parse
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from common.errors import ConfigError, TeleteachError

_log = logging.getLogger("teleteach.dashboard")

APPLICATION_ID = "teleteach"
ROLES = ("teacher", "student")
SIM_TIME = "sim_time"  # duration timeline, seconds of simulated time
WALL_TIME = "wall_time"  # timestamp timeline, seconds since the epoch
DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
MODES = ("off", "spawn", "serve", "connect", "save")

# Scalar signals of each station, relative to its root (/<role>/...).
STUDENT_SCALARS = (
    "position/x",
    "position/y",
    "position/z",
    "reference/x",
    "reference/y",
    "reference/z",
    "force/fz",
    "force/fz_ref",
    "frequency/omega",
    "frequency/x",
    "frequency/y",
    "frequency/z",
    "eta",
    "network/delay_ms",
    "network/lost",
    "tdpa/observed_j",
)
TEACHER_SCALARS = (
    "render/fz",
    "operator_force",
    "network/delay_ms",
    "network/lost",
    "tdpa/observed_j",
)
DEFAULT_SCALARS = {"student": STUDENT_SCALARS, "teacher": TEACHER_SCALARS}

# Where each station's arm is drawn in the shared 3-D view: the teacher beside the student.
WORLD_OFFSET_M = {"student": (0.0, 0.0, 0.0), "teacher": (0.0, 1.0, 0.0)}
# The student's table (common.sim: half extents (0.35, 0.5, 0.02), top at z = 0.20, x = 0.55).
TABLE_CENTER_M = (0.55, 0.0, 0.18)
TABLE_HALF_SIZE_M = (0.35, 0.5, 0.02)
FORCE_ARROW_M_PER_N = 0.01  # 20 N draws a 0.2 m arrow

_BLUE, _ORANGE, _GREEN, _RED, _PURPLE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
)
# Legend name and colour of the known signals (entity path relative to the role root).
_SERIES = {
    "position/x": ("x (SR)", _BLUE),
    "position/y": ("y (SR)", _BLUE),
    "position/z": ("z (SR)", _BLUE),
    "reference/x": ("x (DMP ref)", _ORANGE),
    "reference/y": ("y (DMP ref)", _ORANGE),
    "reference/z": ("z (DMP ref)", _ORANGE),
    "force/fz": ("fz", _BLUE),
    "force/fz_ref": ("fz ref", _ORANGE),
    "render/fz": ("fz rendered", _GREEN),
    "frequency/omega": ("Ω learned [rad/s]", _PURPLE),
    "frequency/x": ("ω_x", _BLUE),
    "frequency/y": ("ω_y", _ORANGE),
    "frequency/z": ("ω_z", _GREEN),
    "eta": ("η autonomy", _BLUE),
    "operator_force": ("|F operator| [N]", _RED),
    "network/delay_ms": ("delay [ms]", None),
    "network/lost": ("lost", None),
    "tdpa/observed_j": ("observed energy [J]", None),
}
_ROLE_COLOR = {"student": _BLUE, "teacher": _GREEN}
_CYCLE_PALETTE = np.array(
    [
        (68, 1, 84),
        (72, 40, 120),
        (62, 74, 137),
        (49, 104, 142),
        (38, 130, 142),
        (31, 158, 137),
        (53, 183, 121),
        (109, 205, 89),
        (180, 222, 44),
        (253, 231, 37),
    ],
    dtype=np.uint8,
)


# --------------------------------------------------------------------------------------------
# Configuration


@dataclass(frozen=True)
class DashboardConfig:
    """What ``--rerun`` asks for. ``mode``: ``off`` | ``spawn`` | ``serve`` | ``connect[:URL]``
    | ``save:PATH.rrd``; ``url`` overrides where ``serve``/``connect`` connect to."""

    mode: str = "off"
    scalar_hz: float = 100.0
    spatial_hz: float = 30.0
    batch_s: float = 0.1  # seal and send a batch every this much simulated time
    url: str | None = None
    grpc_port: int = DEFAULT_GRPC_PORT
    web_port: int = DEFAULT_WEB_PORT

    def __post_init__(self) -> None:
        kind, _, arg = self.mode.partition(":")
        if kind not in MODES:
            raise ConfigError(
                f"--rerun: unknown mode {self.mode!r}; expected one of off, spawn, serve, "
                "connect[:URL], save:PATH.rrd"
            )
        if kind == "save":
            if not arg.strip():
                raise ConfigError(f"--rerun: {self.mode!r} needs a file, e.g. save:run.rrd")
            if Path(arg).suffix != ".rrd":
                raise ConfigError(f"--rerun: {self.mode!r}: the file must end in .rrd")
        elif kind == "connect":
            if arg and not arg.startswith(("rerun://", "rerun+http://", "rerun+https://")):
                raise ConfigError(
                    f"--rerun: {self.mode!r}: the URL must be rerun+http://HOST:PORT/proxy"
                )
        elif arg:
            raise ConfigError(f"--rerun: mode {kind!r} takes no argument, got {self.mode!r}")
        if not 0.0 < self.scalar_hz <= 10_000.0:
            raise ConfigError(f"rerun scalar_hz must be in (0, 10000] Hz, got {self.scalar_hz}")
        if not 0.0 < self.spatial_hz <= 1000.0:
            raise ConfigError(f"rerun spatial_hz must be in (0, 1000] Hz, got {self.spatial_hz}")
        if not 0.001 <= self.batch_s <= 10.0:
            raise ConfigError(f"rerun batch_s must be in [0.001, 10] s, got {self.batch_s}")
        for name in ("grpc_port", "web_port"):
            port = getattr(self, name)
            if not 0 < port < 65536:
                raise ConfigError(f"rerun {name} must be in [1, 65535], got {port}")

    @property
    def kind(self) -> str:
        return self.mode.partition(":")[0]

    @property
    def enabled(self) -> bool:
        return self.kind != "off"

    @property
    def path(self) -> Path | None:
        """The ``.rrd`` file of ``save`` mode (None otherwise)."""
        return Path(self.mode.partition(":")[2]) if self.kind == "save" else None

    @property
    def connect_url(self) -> str:
        """Where ``serve`` / ``connect`` connect to when not serving themselves."""
        arg = self.mode.partition(":")[2] if self.kind == "connect" else ""
        return self.url or arg or grpc_url(self.grpc_port)


def parse_mode(text: str, **overrides) -> DashboardConfig:
    """``--rerun`` text to a config; :class:`ConfigError` (naming the value) if it is invalid.
    ``overrides`` are other :class:`DashboardConfig` fields (rates, ports)."""
    if not isinstance(text, str):
        raise ConfigError(f"--rerun expects a string, got {text!r}")
    return DashboardConfig(mode=text.strip(), **overrides)


def grpc_url(port: int = DEFAULT_GRPC_PORT, host: str = "127.0.0.1") -> str:
    return f"rerun+http://{host}:{port}/proxy"


def part_path(path: Path, role: str) -> Path:
    """The file one station process writes in ``save`` mode: ``run.rrd`` → ``run.teacher.rrd``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.{role}{path.suffix}")


# --------------------------------------------------------------------------------------------
# Blueprint


def _series_view(name: str, paths: Sequence[str]) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin="/", contents=list(paths), name=name, plot_legend=rrb.PlotLegend(visible=True)
    )


def blueprint(dmp_center_xy: tuple[float, float] = (0.55, 0.0)) -> rrb.Blueprint:
    """The layout the viewer opens on: the 3-D world and the learned x-y cycles on the left, the
    time series (position vs DMP reference per axis, forces, ω, η, network, TDPA) on the right.
    ``dmp_center_xy`` is where the top-down camera of the x-y view looks (the task centre)."""
    cx, cy = dmp_center_xy
    world = rrb.Spatial3DView(
        origin="/",
        contents=[
            "/world/**",
            "/student/arm",
            "/student/contact_force",
            "/teacher/arm",
            "/teacher/contact_force",
        ],
        name="World: student (front) and teacher (y + 1 m)",
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=(2.2, -0.9, 1.3),
            look_target=(0.3, 0.5, 0.3),
            eye_up=(0.0, 0.0, 1.0),
        ),
    )
    dmp_xy = rrb.Spatial3DView(
        origin="/student/dmp_xy",
        contents=["/student/dmp_xy"],
        name="Learned DMP x-y, one strip per cycle",
        # Looking down -z with +y up: x to the right, y up (a 2-D view would draw y down).
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=(cx, cy, 0.4),
            look_target=(cx, cy, 0.0),
            eye_up=(0.0, 1.0, 0.0),
        ),
        line_grid=rrb.LineGrid3D(visible=True, plane=rr.components.Plane3D.XY),
        # Every cycle up to the time cursor, not only the latest.
        time_ranges=rrb.VisibleTimeRange(
            SIM_TIME,
            start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        ),
    )
    axes = [
        _series_view(
            f"{a}: SR position vs DMP reference [m]",
            [f"/student/position/{a}", f"/student/reference/{a}"],
        )
        for a in "xyz"
    ]
    force = _series_view(
        "Contact force fz and reference [N]",
        ["/student/force/fz", "/student/force/fz_ref", "/teacher/render/fz"],
    )
    omega = _series_view(
        "Learned frequencies ω_x, ω_y, ω_z and Ω [rad/s]",
        [f"/student/frequency/{a}" for a in ("omega", "x", "y", "z")],
    )
    autonomy = _series_view(
        "Autonomy η and operator force", ["/student/eta", "/teacher/operator_force"]
    )
    delay = _series_view(
        "Network delay [ms]", ["/student/network/delay_ms", "/teacher/network/delay_ms"]
    )
    lost = _series_view("Packets lost", ["/student/network/lost", "/teacher/network/lost"])
    tdpa = _series_view(
        "TDPA observed energy [J]", ["/teacher/tdpa/observed_j", "/student/tdpa/observed_j"]
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(world, dmp_xy, row_shares=[3, 2]),
            rrb.Vertical(
                rrb.Horizontal(*axes),
                rrb.Horizontal(force, omega, autonomy),
                rrb.Horizontal(delay, lost, tdpa),
            ),
            column_shares=[2, 3],
        ),
        # follow the newest data: live, the present; opening a saved run, its end
        rrb.TimePanel(timeline=SIM_TIME, play_state="following"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )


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
                return None
            rr.spawn(
                port=cfg.grpc_port, recording=rec, executable_path=exe, hide_welcome_screen=True
            )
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
        rec.send_recording_name(session)
        rec.send_blueprint(bp, make_active=True, make_default=True)
        return rec
    except Exception as e:  # the viewer side must never stop a station
        _log.warning("--rerun %s: could not open the dashboard (%s); dashboard off", cfg.mode, e)
        return None


def close_stream(stream: rr.RecordingStream | None, timeout_s: float = 5.0) -> None:
    """Flush a stream's sink (the .rrd file is complete afterwards) and disconnect it. Call once
    per stream, after every :class:`StationLogger` on it was closed."""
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
# Arrow encoding of the batches (the fast path)
#
# ``send_columns`` costs ~100-200 µs per entity per call here, whatever the number of rows, most
# of it in Python (archetype conversion). One Arrow record batch holding the columns of several
# entities, tagged with Rerun's column metadata and sent with ``rr.send_record_batch`` (split per
# entity in Rust), costs about as much as one ``send_columns``. The types are checked once
# against what rerun's own archetypes produce; on any mismatch the logger falls back to
# ``send_columns``.

_FSL3 = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)  # one Vec3D / Position3D
_VEC3_CELL = pa.list_(_FSL3)  # a row of Position3D / Vector3D
_STRIP = pa.list_(pa.field("item", _FSL3, nullable=False))  # one LineStrip3D
_STRIPS_CELL = pa.list_(_STRIP)  # a row of LineStrip3D
_KIND_DATA = {rr.RERUN_KIND: b"data"}
_INDEX_FIELDS = (
    pa.field(
        SIM_TIME,
        pa.duration("ns"),
        nullable=False,
        metadata={rr.RERUN_KIND: rr.RERUN_KIND_INDEX, rr.SORBET_INDEX_NAME: SIM_TIME},
    ),
    pa.field(
        WALL_TIME,
        pa.timestamp("ns"),
        nullable=False,
        metadata={rr.RERUN_KIND: rr.RERUN_KIND_INDEX, rr.SORBET_INDEX_NAME: WALL_TIME},
    ),
)
# component -> (archetype, component type, Arrow type of a row)
_EXPECTED = {
    "Scalars:scalars": ("Scalars", "Scalar", pa.list_(pa.float64())),
    "LineStrips3D:strips": ("LineStrips3D", "LineStrip3D", _STRIPS_CELL),
    "Points3D:positions": ("Points3D", "Position3D", _VEC3_CELL),
    "Arrows3D:origins": ("Arrows3D", "Position3D", _VEC3_CELL),
    "Arrows3D:vectors": ("Arrows3D", "Vector3D", _VEC3_CELL),
}


@functools.cache
def fast_path_available() -> bool:
    """Whether this rerun encodes the logged archetypes as this module does (checked once)."""
    try:
        z = np.zeros((1, 2, 3))
        probes = (
            rr.Scalars.columns(scalars=np.zeros(1)),
            rr.LineStrips3D.columns(strips=z),
            rr.Points3D.columns(positions=z[0]),
            rr.Arrows3D.columns(origins=z[0], vectors=z[0]),
        )
        got = {}
        for cols in probes:
            for c in cols:
                d = c.component_descriptor()
                got[d.component] = (d.archetype, d.component_type, c.as_arrow_array().type)
        for comp, (arch, ctype, typ) in _EXPECTED.items():
            if got.get(comp) != (f"rerun.archetypes.{arch}", f"rerun.components.{ctype}", typ):
                return False
        return callable(getattr(rr, "send_record_batch", None))
    except Exception:
        return False


def _field(entity: str, component: str, typ: pa.DataType) -> pa.Field:
    arch, ctype, _ = _EXPECTED[component]
    return pa.field(
        f"{entity}:{component}",
        typ,
        metadata={
            **_KIND_DATA,
            rr.SORBET_ENTITY_PATH: entity,
            rr.SORBET_ARCHETYPE_NAME: f"rerun.archetypes.{arch}",
            rr.SORBET_COMPONENT: component,
            rr.SORBET_COMPONENT_TYPE: f"rerun.components.{ctype}",
        },
    )


def _buf(typ: pa.DataType, values: np.ndarray) -> pa.Array:
    """A primitive Arrow array over a contiguous numpy array, zero-copy (``pa.array(x,
    type=...)`` costs 5-10x more per call, which matters at ~10 arrays per send)."""
    values = np.ascontiguousarray(values)
    return pa.Array.from_buffers(typ, len(values), [None, pa.py_buffer(values)])


_F32, _F64, _I32 = pa.float32(), pa.float64(), pa.int32()
_DURATION_NS, _TIMESTAMP_NS = pa.duration("ns"), pa.timestamp("ns")


def _time_arrays(t_sim: np.ndarray, t_wall: np.ndarray) -> list[pa.Array]:
    return [
        _buf(_DURATION_NS, np.round(t_sim * 1e9).astype(np.int64)),
        _buf(_TIMESTAMP_NS, np.round(t_wall * 1e9).astype(np.int64)),
    ]


def _vec3(values: np.ndarray) -> pa.Array:
    flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
    return pa.Array.from_buffers(_FSL3, len(flat) // 3, [None], children=[_buf(_F32, flat)])


def _offsets(lengths: np.ndarray) -> pa.Array:
    out = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=out[1:])
    return _buf(_I32, out)


def _uniform_offsets(rows: int, step: int) -> pa.Array:
    return _buf(_I32, np.arange(0, (rows + 1) * step, step, dtype=np.int32))


# --------------------------------------------------------------------------------------------
# Logging one station


def _every(dt: float, hz: float) -> float:
    """Samples per tick (≤ 1): tick k is due when floor(k·r) steps."""
    return min(1.0, dt * hz)


def _due(k: int, r: float) -> bool:
    if k <= 0 or r >= 1.0:
        return True
    return math.floor(k * r + 1e-9) != math.floor((k - 1) * r + 1e-9)


def _time_columns(t_sim: np.ndarray, t_wall: np.ndarray) -> list:
    return [
        rr.TimeColumn(SIM_TIME, duration=t_sim),
        rr.TimeColumn(WALL_TIME, timestamp=t_wall),
    ]


class StationLogger:
    """Decimated, batched logging of one station's signals under ``/<role>/...``.

    Call :meth:`scalars` when :meth:`due_scalar` (k = tick index), :meth:`arm` when
    :meth:`due_spatial`, :meth:`dmp_cycle` once per learned period, :meth:`close` at the end.
    With ``stream=None`` every method is a no-op, so a station can hold one unconditionally.

    Entities: ``/<role>/<name>`` (Scalars) for each name in ``scalar_paths``; ``/<role>/arm``
    (LineStrips3D through the link origins + Points3D at them, offset by ``world_offset``);
    ``/<role>/contact_force`` (Arrows3D); ``/<role>/dmp_xy`` (LineStrips3D, z = 0, one row per
    cycle); the student also logs ``/world/table`` (static Boxes3D).

    Cost: rows go into preallocated arrays; every ``batch_s`` of samples a batch is sealed into
    a few send units (up to ``entities_per_send`` scalar entities each, the arm with its force
    arrow as one), and each logging call sends at most one unit (more only if a backlog
    builds), so one call costs at most one send (a few hundred µs) and nothing in between.
    """

    def __init__(
        self,
        stream: rr.RecordingStream | None,
        role: str,
        cfg: DashboardConfig,
        dt: float,
        scalar_paths: Sequence[str] | None = None,
        *,
        world_offset: Sequence[float] | None = None,
        table: bool | None = None,
        force_scale_m_per_n: float = FORCE_ARROW_M_PER_N,
        entities_per_send: int = 8,
        fast: bool | None = None,
    ) -> None:
        if role not in ROLES:
            raise ConfigError(f"StationLogger role must be one of {ROLES}, got {role!r}")
        if not dt > 0.0:
            raise ConfigError(f"StationLogger dt must be > 0 s, got {dt}")
        if entities_per_send < 1:
            raise ConfigError(f"entities_per_send must be >= 1, got {entities_per_send}")
        self.stream = stream
        self.role = role
        self.cfg = cfg
        self.dt = dt
        self.root = f"/{role}"
        paths = DEFAULT_SCALARS[role] if scalar_paths is None else scalar_paths
        self.scalar_paths = tuple(p.strip("/") for p in paths)
        if len(set(self.scalar_paths)) != len(self.scalar_paths):
            raise ConfigError(f"StationLogger: duplicate scalar paths in {self.scalar_paths}")
        self._col = {name: i for i, name in enumerate(self.scalar_paths)}
        self._entity = [f"{self.root}/{name}" for name in self.scalar_paths]
        self._r_scalar = _every(dt, cfg.scalar_hz)
        self._r_spatial = _every(dt, cfg.spatial_hz)
        self._offset = np.asarray(
            world_offset if world_offset is not None else WORLD_OFFSET_M[role], dtype=float
        )
        self._force_scale = force_scale_m_per_n
        self._group = entities_per_send
        self._fast = fast_path_available() if fast is None else fast and fast_path_available()
        self._schemas: dict[tuple, pa.Schema] = {}
        # Preallocated batch buffers (NaN = not given in that row; such rows are not sent).
        self._cap_s = max(1, math.ceil(cfg.batch_s * min(cfg.scalar_hz, 1.0 / dt) - 1e-9))
        self._cap_a = max(1, math.ceil(cfg.batch_s * min(cfg.spatial_hz, 1.0 / dt) - 1e-9))
        self._s_val = np.full((len(self.scalar_paths), self._cap_s), np.nan)
        self._s_sim = np.zeros(self._cap_s)
        self._s_wall = np.zeros(self._cap_s)
        self._n_s = 0
        self._a_pos: np.ndarray | None = None  # (cap, n_links, 3), allocated at the first arm()
        self._a_org = np.zeros((self._cap_a, 3))
        self._a_vec = np.zeros((self._cap_a, 3))
        self._a_has = np.zeros(self._cap_a, dtype=bool)
        self._a_sim = np.zeros(self._cap_a)
        self._a_wall = np.zeros(self._cap_a)
        self._n_a = 0
        self._arrow_used = False
        self._n_cycles = 0
        self._pending: deque = deque()
        self._failed = False
        self._closed = False
        self.units_sent = 0
        if stream is not None:
            self._log_static(table if table is not None else role == "student")

    # -- decimation ------------------------------------------------------------------------

    def due_scalar(self, k: int) -> bool:
        """Whether tick ``k`` (0, 1, …) carries a scalar row (``scalar_hz``, exact on average)."""
        return self.stream is not None and _due(k, self._r_scalar)

    def due_spatial(self, k: int) -> bool:
        """Whether tick ``k`` carries an arm pose (``spatial_hz``)."""
        return self.stream is not None and _due(k, self._r_spatial)

    # -- logging ---------------------------------------------------------------------------

    def scalars(
        self,
        t_sim: float,
        t_wall: float | None,
        values: Mapping[str, float] | Sequence[float] | np.ndarray,
    ) -> None:
        """Buffer one row: ``values`` by name (a subset of ``scalar_paths``; the others are not
        logged in this row), or every value in ``scalar_paths`` order (NaN = not logged).
        ``t_wall`` in seconds since the epoch (None: now)."""
        if self.stream is None:
            return
        i = self._n_s
        if not isinstance(values, Mapping):
            self._s_val[:, i] = values
        else:
            col = self._col
            buf = self._s_val
            for name, v in values.items():
                j = col.get(name)
                if j is None:
                    raise KeyError(
                        f"{self.root}: unknown scalar {name!r}; known: {self.scalar_paths}"
                    )
                buf[j, i] = v
        self._s_sim[i] = t_sim
        self._s_wall[i] = time.time() if t_wall is None else t_wall
        self._n_s = i + 1
        if self._n_s == self._cap_s:
            self._seal_scalars()
        self.pump()

    def arm(
        self,
        t_sim: float,
        t_wall: float | None,
        link_positions: np.ndarray,
        contact_point: np.ndarray | None = None,
        contact_force: np.ndarray | None = None,
    ) -> None:
        """Buffer one arm pose: ``link_positions`` (n, 3), the link-frame origins base → tool in
        the station's base frame (e.g. Pinocchio ``data.oMf[fid].translation``), drawn as a
        skeleton. ``contact_force`` (3,) [N] is drawn as an arrow from ``contact_point``
        (default: the last link position), scaled by ``force_scale_m_per_n``; rows without
        it show no arrow."""
        if self.stream is None:
            return
        pos = np.asarray(link_positions, dtype=float)
        if self._a_pos is None:
            if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 2:
                raise ValueError(f"{self.root}: link_positions must be (n>=2, 3), got {pos.shape}")
            self._a_pos = np.zeros((self._cap_a, *pos.shape))
        elif pos.shape != self._a_pos.shape[1:]:
            raise ValueError(
                f"{self.root}: link_positions shape {pos.shape}, expected {self._a_pos.shape[1:]}"
            )
        i = self._n_a
        np.add(pos, self._offset, out=self._a_pos[i])
        if contact_force is not None:
            origin = pos[-1] if contact_point is None else contact_point
            np.add(origin, self._offset, out=self._a_org[i])
            np.multiply(contact_force, self._force_scale, out=self._a_vec[i])
            self._a_has[i] = True
            self._arrow_used = True
        else:
            self._a_has[i] = False
        self._a_sim[i] = t_sim
        self._a_wall[i] = time.time() if t_wall is None else t_wall
        self._n_a = i + 1
        if self._n_a == self._cap_a:
            self._seal_arm()
        self.pump()

    def dmp_cycle(self, t_sim: float, xy: np.ndarray, t_wall: float | None = None) -> None:
        """One learned cycle of the DMP in the x-y plane, ``xy`` (m, 2) [m], logged as one strip
        at ``t_sim`` under ``/<role>/dmp_xy`` (z = 0, coloured by cycle number)."""
        if self.stream is None:
            return
        xy = np.asarray(xy, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 2:
            raise ValueError(f"{self.root}: dmp_cycle xy must be (m>=2, 2), got {xy.shape}")
        pts = np.zeros((1, xy.shape[0], 3))
        pts[0, :, :2] = xy
        color = _CYCLE_PALETTE[self._n_cycles % len(_CYCLE_PALETTE)][None, :]
        self._n_cycles += 1
        wall = time.time() if t_wall is None else t_wall
        self._pending.append(("dmp", np.array([t_sim]), np.array([wall]), pts, color))
        self.pump()

    # -- sending ---------------------------------------------------------------------------

    def pump(self, max_units: int | None = None) -> int:
        """Send sealed units: one per call, more if a backlog builds (called by every logging
        call; call it on idle ticks too if you like). Returns how many were sent."""
        n = len(self._pending)
        if n == 0:
            return 0
        if max_units is None:
            max_units = 1 if n <= 4 else math.ceil(n / 4)
        sent = 0
        while self._pending and sent < max_units:
            self._send(self._pending.popleft())
            sent += 1
        return sent

    def flush(self) -> None:
        """Seal the partial batches and send everything buffered (not waiting for the sink)."""
        if self.stream is None:
            return
        if self._n_s:
            self._seal_scalars()
        if self._n_a:
            self._seal_arm()
        while self._pending:
            self._send(self._pending.popleft())

    def close(self) -> None:
        """Flush; the logger is a no-op afterwards. The stream itself is closed by
        :func:`close_stream` (it may be shared by both stations)."""
        if self._closed:
            return
        self.flush()
        self._closed = True
        self.stream = None

    @property
    def pending(self) -> int:
        """Sealed units not sent yet."""
        return len(self._pending)

    def _seal_scalars(self) -> None:
        n = self._n_s
        vals = self._s_val[:, :n]
        given = ~np.isnan(vals)
        t_sim = self._s_sim[:n].copy()
        t_wall = self._s_wall[:n].copy()
        every = given.all(axis=1)
        full = np.flatnonzero(every)
        for g in range(0, len(full), self._group):
            idx = full[g : g + self._group]
            self._pending.append(("scalars", t_sim, t_wall, tuple(idx), vals[idx].copy()))
        for j in np.flatnonzero(given.any(axis=1) & ~every):  # rows given only in part
            m = given[j]
            self._pending.append(("scalars", t_sim[m], t_wall[m], (j,), vals[j : j + 1, m].copy()))
        vals.fill(np.nan)
        self._n_s = 0

    def _seal_arm(self) -> None:
        n = self._n_a
        arrow = None
        if self._arrow_used:
            has = self._a_has[:n]
            arrow = (self._a_org[:n][has].copy(), self._a_vec[:n][has].copy(), has.astype(int))
        self._pending.append(
            (
                "spatial",
                self._a_sim[:n].copy(),
                self._a_wall[:n].copy(),
                self._a_pos[:n].copy(),
                arrow,
            )
        )
        self._n_a = 0

    def _send(self, unit: tuple) -> None:
        stream = self.stream
        if stream is None:
            return
        kind, t_sim, t_wall, *rest = unit
        try:
            if kind == "scalars":
                idx, vals = rest
                if self._fast:
                    self._send_scalars_fast(stream, t_sim, t_wall, idx, vals)
                else:
                    cols = _time_columns(t_sim, t_wall)
                    for j, v in zip(idx, vals, strict=True):
                        stream.send_columns(self._entity[j], cols, rr.Scalars.columns(scalars=v))
            elif kind == "spatial":
                pos, arrow = rest
                if self._fast:
                    self._send_spatial_fast(stream, t_sim, t_wall, pos, arrow)
                else:
                    self._send_spatial_columns(stream, t_sim, t_wall, pos, arrow)
            elif kind == "dmp":  # about once a second: the plain API is fine
                pts, color = rest
                stream.send_columns(
                    f"{self.root}/dmp_xy",
                    _time_columns(t_sim, t_wall),
                    rr.LineStrips3D.columns(strips=pts, colors=color),
                )
            else:  # pragma: no cover
                raise AssertionError(kind)
            self.units_sent += 1
        except Exception as e:  # never into the control loop
            if not self._failed:
                self._failed = True
                _log.warning(
                    "Rerun: logging %s/%s failed (%s); further failures are silent",
                    self.root,
                    kind,
                    e,
                )

    def _send_scalars_fast(self, stream, t_sim, t_wall, idx: tuple, vals: np.ndarray) -> None:
        key = ("scalars", idx)
        schema = self._schemas.get(key)
        if schema is None:
            fields = [_field(self._entity[j], "Scalars:scalars", _F64) for j in idx]
            schema = self._schemas[key] = pa.schema([*_INDEX_FIELDS, *fields])
        arrays = [*_time_arrays(t_sim, t_wall), *(_buf(_F64, v) for v in vals)]
        rr.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema), recording=stream)

    def _send_spatial_fast(self, stream, t_sim, t_wall, pos: np.ndarray, arrow) -> None:
        rows, n_links = pos.shape[:2]
        key = ("spatial", arrow is not None)
        schema = self._schemas.get(key)
        if schema is None:
            arm = f"{self.root}/arm"
            fields = [
                _field(arm, "LineStrips3D:strips", _STRIPS_CELL),
                _field(arm, "Points3D:positions", _VEC3_CELL),
            ]
            if arrow is not None:
                force = f"{self.root}/contact_force"
                fields += [
                    _field(force, "Arrows3D:origins", _VEC3_CELL),
                    _field(force, "Arrows3D:vectors", _VEC3_CELL),
                ]
            schema = self._schemas[key] = pa.schema([*_INDEX_FIELDS, *fields])
        points = _vec3(pos)
        per_row = _uniform_offsets(rows, n_links)
        strip = pa.ListArray.from_arrays(per_row, points, type=_STRIP)
        arrays = [
            *_time_arrays(t_sim, t_wall),
            pa.ListArray.from_arrays(_uniform_offsets(rows, 1), strip, type=_STRIPS_CELL),
            pa.ListArray.from_arrays(per_row, points, type=_VEC3_CELL),
        ]
        if arrow is not None:
            origins, vectors, lengths = arrow
            offs = _offsets(lengths)
            arrays += [
                pa.ListArray.from_arrays(offs, _vec3(origins), type=_VEC3_CELL),
                pa.ListArray.from_arrays(offs, _vec3(vectors), type=_VEC3_CELL),
            ]
        rr.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema), recording=stream)

    def _send_spatial_columns(self, stream, t_sim, t_wall, pos: np.ndarray, arrow) -> None:
        rows, n_links = pos.shape[:2]
        cols = _time_columns(t_sim, t_wall)
        stream.send_columns(
            f"{self.root}/arm",
            cols,
            [
                *rr.LineStrips3D.columns(strips=pos),
                *rr.Points3D.columns(positions=pos.reshape(-1, 3)).partition([n_links] * rows),
            ],
        )
        if arrow is not None:
            origins, vectors, lengths = arrow
            stream.send_columns(
                f"{self.root}/contact_force",
                cols,
                rr.Arrows3D.columns(origins=origins, vectors=vectors).partition(lengths),
            )

    def _log_static(self, table: bool) -> None:
        stream = self.stream
        try:
            stream.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            for name, entity in zip(self.scalar_paths, self._entity, strict=True):
                label, color = _SERIES.get(name, (name, None))
                if color is None:
                    color = _ROLE_COLOR[self.role]
                stream.log(
                    entity,
                    rr.SeriesLines(names=f"{self.role}: {label}", colors=[color], widths=1.5),
                    static=True,
                )
            color = _ROLE_COLOR[self.role]
            stream.log(
                f"{self.root}/arm",
                rr.LineStrips3D.from_fields(colors=[color], radii=0.02),
                rr.Points3D.from_fields(colors=[(40, 40, 40)], radii=0.03),
                static=True,
            )
            stream.log(
                f"{self.root}/contact_force",
                rr.Arrows3D.from_fields(colors=[_RED], radii=0.008),
                static=True,
            )
            if self.role == "student":
                stream.log(
                    f"{self.root}/dmp_xy", rr.LineStrips3D.from_fields(radii=0.001), static=True
                )
            if table:
                stream.log(
                    "/world/table",
                    rr.Boxes3D(
                        centers=[np.add(TABLE_CENTER_M, self._offset)],
                        half_sizes=[TABLE_HALF_SIZE_M],
                        colors=[(153, 128, 102)],
                        fill_mode=rr.components.FillMode.Solid,
                    ),
                    static=True,
                )
        except Exception as e:
            self._failed = True
            _log.warning("Rerun: static logging for %s failed (%s)", self.root, e)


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
