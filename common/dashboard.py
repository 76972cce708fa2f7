"""Live dashboard in Rerun: both stations in one recording, side by side (``--rerun``).

Modes (:func:`parse_mode`): ``off``, ``spawn`` (a native viewer; needs a display), ``serve`` (a
gRPC server and a web viewer in this process, or, if the port is taken or ``url`` is set, a
connection to the one that is there), ``connect[:URL]`` (to a viewer/server already running, e.g.
one :func:`~common.dashboard_recording.start_server` started for two station processes),
``save:PATH.rrd``.

One recording: application id ``teleteach``, recording id = the session name, so two processes
logging with the same session land in the same recording. Each station logs under its own root
(``/teacher/...``, ``/student/...``); the shared world (table) is under ``/world``. In ``save`` mode
a station process that knows its role writes ``PATH.<role>.rrd`` (:func:`part_path`), and
:func:`~common.dashboard_recording.merge_recordings` joins the parts into ``PATH`` (``rerun rrd
merge``, bundled with the wheel). A single process logging both stations (lockstep) passes
``role=None`` and writes ``PATH`` directly.

This module holds the configuration and the names the dashboard's modules share; the others:
:mod:`common.dashboard_blueprint` (the layout and the static styling),
:mod:`common.dashboard_recording` (the recording stream, the viewer server, the ``.rrd`` files),
:mod:`common.dashboard_logger` (:class:`~common.dashboard_logger.StationLogger`, the decimated,
batched logging of one station), :mod:`common.dashboard_arrow` (its Arrow encoding) and
:mod:`common.dashboard_worker` (the logging in a process of its own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from common.errors import ConfigError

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


def samples_per_tick(dt: float, hz: float) -> float:
    """A decimation's samples per tick r (≤ 1) at ``hz``: tick k is due when floor(k·r) steps."""
    return min(1.0, dt * hz)


def is_due(k: int, r: float) -> bool:
    """Whether tick ``k`` (0, 1, …) carries a sample at ``r`` samples per tick (exact on
    average: k·r samples by tick k)."""
    if k <= 0 or r >= 1.0:
        return True
    return math.floor(k * r + 1e-9) != math.floor((k - 1) * r + 1e-9)


def delay_ms(delay_s: float | None) -> float:
    """A one-way delay as the dashboard plots it: in ms, to the µs (NaN: none yet). A constant
    delay's float noise (1e-14 ms) would otherwise set the plot's axis at 0.99999999."""
    return float("nan") if delay_s is None else round(1e3 * delay_s, 3)
