"""The dashboard in a process of its own: Rerun's encoding and sending off the control thread.

A :class:`StationLogger` send costs 0.3-1 ms (building Arrow batches, Rerun's chunking), and a
thread in the station's process would take the GIL from the control loop for as long. So a
station logs through a :class:`RemoteLogger` (the same calls, at the same decimated rates):
each call packs its numbers (float32, times float64) into one frame and writes it to a pipe,
a few µs, never blocking (a full pipe drops the frame and counts it). A child process
(``python -m common.dashboard_worker``) reads the frames and logs them with StationLoggers on
its own recording stream, at a lower CPU priority than the stations.

Frame: ``<IBBdd`` (body length, role index, kind, t_sim, t_wall) then float32 values: kind
``s`` scalars in ``scalar_paths`` order (NaN: not in this row), ``a`` the arm's points, its
joint angles, the operator's hand, its contact point and force (NaN: none), ``d`` a DMP
cycle's x-y points, ``q`` the end; with the rolling profile (:mod:`common.dashboard_rolling`)
also ``p`` the pin's two ends, ``h`` the dough's profile points and ``t`` a line of the phase's
log (UTF-8).
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import logging
import math
import os
import select
import struct
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence

import numpy as np

from common.dashboard import DEFAULT_SCALARS, ROLES, DashboardConfig, is_due, samples_per_tick

_log = logging.getLogger("teleteach.dashboard")
_HEAD = struct.Struct("<IBBdd")
_PIPE_BYTES = 1 << 20  # asked of the kernel for the pipe (F_SETPIPE_SZ)
_MAX_FRAME = select.PIPE_BUF  # a frame this long is written whole or not at all
MAX_DMP_POINTS = (_MAX_FRAME - _HEAD.size) // 8  # x-y float32 pairs in one frame
MAX_PROFILE_POINTS = (_MAX_FRAME - _HEAD.size) // 12  # x-y-z float32 triples in one frame
MAX_TEXT_BYTES = _MAX_FRAME - _HEAD.size
ARM_DOF = 7  # the Panda's joint angles in an arm frame (common.dashboard_meshes.ARM_DOF)
_ARM_EXTRA = ARM_DOF + 3 + 6  # after the skeleton: q, the hand, the contact point and force
_NICE = 10  # the worker's niceness: the stations come first
_POLL_S = 0.05  # how often the worker reads the pipe (a 1 MiB pipe holds about 40 s)


class RemoteLogger:
    """A station's dashboard logger whose work happens in the worker process (the
    :class:`~common.dashboard_logger.StationLogger` interface a station uses)."""

    def __init__(
        self,
        fd: int,
        role: str,
        cfg: DashboardConfig,
        dt: float,
        scalar_paths: Sequence[str] | None = None,
    ) -> None:
        self._fd = fd
        self.role = role
        self._role = ROLES.index(role)
        self.scalar_paths = DEFAULT_SCALARS[role] if scalar_paths is None else tuple(scalar_paths)
        self._col = {name: i for i, name in enumerate(self.scalar_paths)}
        self._r_scalar = samples_per_tick(dt, cfg.scalar_hz)
        self._r_spatial = samples_per_tick(dt, cfg.spatial_hz)
        self._row = np.full(len(self.scalar_paths), np.nan, dtype=np.float32)
        self.dropped = 0  # frames the pipe had no room for
        self.sent = 0

    def due_scalar(self, k: int) -> bool:
        return self._fd >= 0 and is_due(k, self._r_scalar)

    def due_spatial(self, k: int) -> bool:
        return self._fd >= 0 and is_due(k, self._r_spatial)

    def scalars(
        self, t_sim: float, t_wall: float | None, values: Mapping[str, float] | Sequence[float]
    ) -> None:
        """One row: by name (the others not logged in it), or every value in ``scalar_paths``
        order (NaN: not logged)."""
        row = self._row
        if isinstance(values, Mapping):
            row.fill(np.nan)
            col = self._col
            for name, v in values.items():
                row[col[name]] = v
        else:
            row[:] = values
        self._write(b"s", t_sim, t_wall, row.tobytes())

    def arm(
        self,
        t_sim,
        t_wall,
        link_positions,
        contact_point=None,
        contact_force=None,
        q=None,
        hand=None,
    ) -> None:
        pts = np.asarray(link_positions, dtype=np.float32).reshape(-1)
        extra = np.full(_ARM_EXTRA, np.nan, dtype=np.float32)  # q, hand, contact point, force
        if q is not None:
            extra[:ARM_DOF] = q
        if hand is not None:
            extra[ARM_DOF : ARM_DOF + 3] = hand
        if contact_force is not None:
            origin = link_positions[-1] if contact_point is None else contact_point
            extra[-6:-3], extra[-3:] = origin, contact_force
        self._write(b"a", t_sim, t_wall, pts.tobytes() + extra.tobytes())

    def dmp_cycle(self, t_sim: float, xy: np.ndarray, t_wall: float | None = None) -> None:
        xy = np.asarray(xy, dtype=np.float32)
        if len(xy) > MAX_DMP_POINTS:  # one frame: the strip, evenly thinned
            xy = xy[np.linspace(0, len(xy) - 1, MAX_DMP_POINTS).round().astype(int)]
        self._write(b"d", t_sim, t_wall, xy.tobytes())

    def pin(self, t_sim: float, t_wall: float | None, ends: np.ndarray) -> None:
        """The rolling pin's axis, its two ends (2, 3) [m]."""
        self._write(b"p", t_sim, t_wall, np.asarray(ends, dtype=np.float32).tobytes())

    def profile(self, t_sim: float, t_wall: float | None, points: np.ndarray) -> None:
        """The dough's top along the stroke (m, 3) [m], thinned to fit one frame."""
        pts = np.asarray(points, dtype=np.float32)
        if len(pts) > MAX_PROFILE_POINTS:
            pts = pts[np.linspace(0, len(pts) - 1, MAX_PROFILE_POINTS).round().astype(int)]
        self._write(b"h", t_sim, t_wall, pts.tobytes())

    def phase(self, t_sim: float, t_wall: float | None, text: str) -> None:
        """One line of the phase's log (cut to fit one frame)."""
        body = text.encode()[:MAX_TEXT_BYTES].decode(errors="ignore").encode()
        self._write(b"t", t_sim, t_wall, body)

    def _write(self, kind: bytes, t_sim: float, t_wall: float | None, body: bytes) -> None:
        if self._fd < 0:
            return
        wall = time.time() if t_wall is None else t_wall
        frame = _HEAD.pack(len(body), self._role, kind[0], t_sim, wall) + body
        try:
            os.write(self._fd, frame)
            self.sent += 1
        except BlockingIOError:
            self.dropped += 1
        except OSError:  # the worker is gone: the station goes on without its dashboard
            self._fd = -1

    def close(self) -> None:
        self._fd = -1


class DashboardWorker:
    """The worker process of one station process (``role``, or both stations when None)."""

    def __init__(
        self,
        cfg: DashboardConfig,
        session: str,
        role: str | None,
        dt: float,
        ready_s: float = 60,
        profile: str | None = None,
    ) -> None:
        self.roles = ROLES if role is None else (role,)
        paths = _scalar_paths(profile)  # a bad profile is refused before the process starts
        read_fd, self._fd = os.pipe()
        ready_r, ready_w = os.pipe()
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
        except OSError:  # a smaller pipe only drops more under a backlog
            pass
        os.set_blocking(self._fd, False)
        spec = {"cfg": dataclasses.asdict(cfg), "session": session, "role": role, "dt": dt}
        spec["profile"] = profile
        cmd = [sys.executable, "-m", "common.dashboard_worker", json.dumps(spec)]
        self.process = subprocess.Popen(
            [*cmd, str(read_fd), str(ready_w)], pass_fds=(read_fd, ready_w), close_fds=True
        )
        os.close(read_fd)
        os.close(ready_w)
        ready, _, _ = select.select([ready_r], [], [], ready_s)
        answer = os.read(ready_r, 16) if ready else b""
        os.close(ready_r)
        self.enabled = answer == b"ok"
        if not self.enabled:  # off, failed, or too slow: the stations run without it
            _log.warning("Rerun: the dashboard process did not start (%r); dashboard off", answer)
            self.close()
        self.loggers = {r: RemoteLogger(self._fd, r, cfg, dt, paths[r]) for r in self.roles}

    def close(self, timeout_s: float = 30.0) -> None:
        """Ask the worker to flush and exit, and wait for it (the .rrd is complete after)."""
        if self._fd >= 0:
            for lg in getattr(self, "loggers", {}).values():
                lg.close()
            os.set_blocking(self._fd, True)
            try:
                os.write(self._fd, _HEAD.pack(0, 0, ord("q"), 0.0, 0.0))
            except OSError:
                pass
            os.close(self._fd)
            self._fd = -1
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            _log.warning("Rerun: the dashboard process did not finish in %g s", timeout_s)
            self.process.kill()
            self.process.wait()

    def dropped(self) -> int:
        return sum(lg.dropped for lg in self.loggers.values())


def _scalar_paths(profile: str | None) -> dict:
    """Each role's scalar paths: the periodic stations' (None) or the rolling ones'."""
    if profile is None:
        return DEFAULT_SCALARS
    from common.dashboard_rolling import PROFILE, ROLLING_SCALARS

    if profile != PROFILE:
        raise ValueError(f"dashboard profile must be None or {PROFILE!r}, got {profile!r}")
    return ROLLING_SCALARS


def _serve(spec: dict, read_fd: int, ready_fd: int) -> None:
    """The worker: open the stream, log every frame, flush and close at the end."""
    from common.dashboard_logger import StationLogger
    from common.dashboard_recording import close_stream, open_stream

    try:
        os.nice(_NICE)
    except OSError:
        pass
    cfg = DashboardConfig(**spec["cfg"])
    logger, layout = StationLogger, None
    if spec.get("profile") is not None:
        from common.dashboard_rolling import RollingLogger, rolling_blueprint

        logger, layout = RollingLogger, rolling_blueprint()
    stream = open_stream(cfg, spec["session"], spec["role"], layout=layout)
    os.write(ready_fd, b"ok" if stream is not None else b"off")
    os.close(ready_fd)
    if stream is None:
        return
    roles = ROLES if spec["role"] is None else (spec["role"],)
    loggers = {ROLES.index(r): logger(stream, r, cfg, spec["dt"]) for r in roles}
    buf = b""
    # polled, not waited on: a reader blocked on the pipe would be woken by every write, and
    # that wake-up is paid inside the station's control tick
    os.set_blocking(read_fd, False)
    try:
        while True:
            try:
                chunk = os.read(read_fd, _PIPE_BYTES)
            except BlockingIOError:
                time.sleep(_POLL_S)
                continue
            if not chunk:
                break
            buf += chunk
            buf, done = _dispatch(buf, loggers)
            if done:
                break
    finally:
        for lg in loggers.values():
            lg.close()
        close_stream(stream)


def _dispatch(buf: bytes, loggers: dict) -> tuple[bytes, bool]:
    """Log every whole frame in ``buf``; the rest of it, and whether the end frame came."""
    at = 0
    while len(buf) - at >= _HEAD.size:
        n, role, kind, t_sim, t_wall = _HEAD.unpack_from(buf, at)
        if len(buf) - at - _HEAD.size < n:
            break
        body = np.frombuffer(buf, dtype=np.float32, count=n // 4, offset=at + _HEAD.size)
        raw = buf[at + _HEAD.size : at + _HEAD.size + n] if kind == ord("t") else b""
        at += _HEAD.size + n
        if kind == ord("q"):
            return b"", True
        lg = loggers.get(role)
        if lg is None:
            continue
        if kind == ord("s"):
            lg.scalars(t_sim, t_wall, body.astype(np.float64))
        elif kind == ord("a"):
            _dispatch_arm(lg, t_sim, t_wall, body)
        elif kind == ord("d"):
            lg.dmp_cycle(t_sim, body.reshape(-1, 2).astype(np.float64), t_wall)
        elif kind in _ROLLING_KINDS and hasattr(lg, "pin"):
            _dispatch_rolling(lg, kind, t_sim, t_wall, body, raw)
    return buf[at:], False


def _dispatch_arm(lg, t_sim: float, t_wall: float, body: np.ndarray) -> None:
    """An arm frame: the skeleton's points, then the joint angles, the hand, the contact point
    and force (NaN: not given)."""
    pts, extra = body[:-_ARM_EXTRA].reshape(-1, 3), body[-_ARM_EXTRA:].astype(np.float64)
    q = None if math.isnan(extra[0]) else extra[:ARM_DOF]
    hand = None if math.isnan(extra[ARM_DOF]) else extra[ARM_DOF : ARM_DOF + 3]
    if math.isnan(extra[-3]):
        lg.arm(t_sim, t_wall, pts, q=q, hand=hand)
    else:
        lg.arm(t_sim, t_wall, pts, extra[-6:-3], extra[-3:], q=q, hand=hand)


_ROLLING_KINDS = (ord("p"), ord("h"), ord("t"))


def _dispatch_rolling(lg, kind: int, t_sim: float, t_wall: float, body, raw: bytes) -> None:
    """A rolling frame to a :class:`~common.dashboard_rolling.RollingLogger`."""
    if kind == ord("p"):
        lg.pin(t_sim, t_wall, body.reshape(2, 3).astype(np.float64))
    elif kind == ord("h"):
        lg.profile(t_sim, t_wall, body.reshape(-1, 3).astype(np.float64))
    else:
        lg.phase(t_sim, t_wall, raw.decode(errors="replace"))


if __name__ == "__main__":
    _serve(json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]))
