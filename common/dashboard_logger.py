"""Logging one station to the dashboard: :class:`StationLogger`.

Cost in the control loop: :class:`StationLogger` is called only at the decimated rates
(:meth:`StationLogger.due_scalar`, :meth:`StationLogger.due_spatial`; ~1 µs a call), buffers rows
in preallocated arrays, and every ``batch_s`` of samples seals them into a few send units (one
Arrow record batch for up to 8 scalar entities, one for the arm and its force arrow), sent with
``rr.send_record_batch`` at most one per logging call (~0.2-0.3 ms each on a 2-vCPU VM), never
one ``rr.log`` per tick. A failure of the viewer side is reported once, never raised into the
station.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np
import pyarrow as pa
import rerun as rr

from common.dashboard import (
    DEFAULT_SCALARS,
    ROLES,
    SIM_TIME,
    WALL_TIME,
    DashboardConfig,
    is_due,
    samples_per_tick,
)
from common.dashboard_arrow import fast_path_available, send_scalars, send_spatial
from common.dashboard_blueprint import (
    CYCLE_PALETTE,
    FORCE_ARROW_M_PER_N,
    WORLD_OFFSET_M,
    log_static,
)
from common.dashboard_meshes import MESH_BATCH_S, MeshRows
from common.errors import ConfigError

_log = logging.getLogger("teleteach.dashboard")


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
    ``/<role>/robot/…`` (the meshes, :mod:`common.dashboard_meshes`); ``/<role>/contact_force``
    (Arrows3D); ``/<role>/dmp_xy`` (LineStrips3D, z = 0, a row per cycle); the student's
    ``/world/table`` (static Boxes3D). Each logging call sends at most one sealed unit (more
    only if a backlog builds): a few hundred µs, and nothing in between.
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
        tool: bool = True,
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
        self._r_scalar = samples_per_tick(dt, cfg.scalar_hz)
        self._r_spatial = samples_per_tick(dt, cfg.spatial_hz)
        self._offset = np.asarray(
            world_offset if world_offset is not None else WORLD_OFFSET_M[role], dtype=float
        )
        self._force_scale = force_scale_m_per_n
        self._tool = tool  # draw the tool's pad with the meshes (not for the rolling pin)
        self._group = entities_per_send
        self._fast = fast_path_available() if fast is None else fast and fast_path_available()
        self._schemas: dict[tuple, pa.Schema] = {}
        self._allocate_buffers(cfg, dt)
        self._n_cycles = 0
        self._pending: deque = deque()
        self._failed = False
        self._closed = False
        self.units_sent = 0
        if stream is not None:
            table = table if table is not None else role == "student"
            if not log_static(stream, role, self.scalar_paths, self._entity, self._offset, table):
                self._failed = True

    def _allocate_buffers(self, cfg: DashboardConfig, dt: float) -> None:
        """The preallocated batch buffers (NaN = not given in that row; such rows are not
        sent), sized for ``batch_s`` of samples at the decimated rates."""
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
        self._a_mesh: MeshRows | None = None  # the joint angles, from the first arm(q=…)
        self._n_a = 0
        self._arrow_used = False

    # -- decimation ------------------------------------------------------------------------

    def due_scalar(self, k: int) -> bool:
        """Whether tick ``k`` (0, 1, …) carries a scalar row (``scalar_hz``, exact on average)."""
        return self.stream is not None and is_due(k, self._r_scalar)

    def due_spatial(self, k: int) -> bool:
        """Whether tick ``k`` carries an arm pose (``spatial_hz``)."""
        return self.stream is not None and is_due(k, self._r_spatial)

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
        q: np.ndarray | None = None,
        hand: np.ndarray | None = None,
    ) -> None:
        """Buffer one arm pose: ``link_positions`` (n, 3), the link-frame origins base → tool in
        the station's base frame (e.g. Pinocchio ``data.oMf[fid].translation``), drawn as a
        skeleton. ``contact_force`` (3,) [N] is drawn as an arrow from ``contact_point``
        (default: the last link position), scaled by ``force_scale_m_per_n``; rows without
        it show no arrow. With the joint angles ``q`` (7,) [rad] the arm is also drawn with its
        meshes and its tool's pad at the last link position (:mod:`common.dashboard_meshes`),
        and with ``hand`` (3,) [m] the operator's hand holding it."""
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
        if q is not None:
            self._buffer_meshes(t_sim, self._a_wall[i], q, hand, pos[-1])
        self._n_a = i + 1
        if self._n_a == self._cap_a:
            self._seal_arm()
        self.pump()

    def _buffer_meshes(self, t_sim, t_wall, q, hand, tool_point) -> None:
        """This pose for the meshes; the meshes are made and logged at the first pose that has
        them (a failure leaves the skeleton alone)."""
        if self._a_mesh is None:
            if self._failed or not self._fast:  # the meshes go by the Arrow path only
                return
            try:
                rows = max(1, math.ceil(MESH_BATCH_S * min(self.cfg.spatial_hz, 1.0 / self.dt)))
                self._a_mesh = MeshRows(self.stream, self.root, self.role, rows, self._tool)
            except Exception as e:
                self._report_failure("robot", e)
                return
        if self._a_mesh.put(t_sim, t_wall, q, hand, tool_point):
            self._pending.append(("meshes", *self._a_mesh.seal()))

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
        color = CYCLE_PALETTE[self._n_cycles % len(CYCLE_PALETTE)][None, :]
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
        if self._a_mesh is not None and self._a_mesh.n:
            self._pending.append(("meshes", *self._a_mesh.seal()))
        while self._pending:
            self._send(self._pending.popleft())

    def close(self) -> None:
        """Flush; the logger is a no-op afterwards. The stream itself is closed by
        :func:`~common.dashboard_recording.close_stream` (it may be shared by both stations)."""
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
                    send_scalars(stream, self._schemas, self._entity, t_sim, t_wall, idx, vals)
                else:
                    cols = _time_columns(t_sim, t_wall)
                    for j, v in zip(idx, vals, strict=True):
                        stream.send_columns(self._entity[j], cols, rr.Scalars.columns(scalars=v))
            elif kind == "spatial":
                pos, arrow = rest
                if self._fast:
                    send_spatial(stream, self._schemas, self.root, t_sim, t_wall, pos, arrow)
                else:
                    self._send_spatial_columns(stream, t_sim, t_wall, pos, arrow)
            elif kind == "meshes":  # every link's transform in one record batch
                (unit,) = rest
                self._a_mesh.send(stream, (t_sim, t_wall), unit, self._offset, self._schemas)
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
            self._report_failure(kind, e)

    def _report_failure(self, kind: str, e: Exception) -> None:
        """Warn once that the viewer side failed; later failures are silent."""
        if not self._failed:
            self._failed = True
            _log.warning(
                "Rerun: logging %s/%s failed (%s); further failures are silent", self.root, kind, e
            )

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
