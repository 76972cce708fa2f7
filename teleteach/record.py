"""``teleteach record``: both stations' state streams into an MCAP file, in its own process.

Zenoh's callbacks only stamp each frame with its receive time and queue it (never blocking: a
full queue drops and counts); a writer thread drains the queue into the file
(:class:`teleteach.recording.RecordingWriter`), whose chunk compression takes milliseconds.
"""

from __future__ import annotations

import dataclasses
import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from common.errors import TransportError
from common.transport import ROLES, alive_key, state_key
from common.zenoh_link import PeerWatch, ZenohConfig, open_session, subscribe_bytes
from teleteach.recording import CHUNK_BYTES, RecordingError, RecordingWriter

_STOP = None  # the writer thread's end-of-queue marker
_SWITCH_S = 2e-4  # the GIL's switch interval while recording, s


@dataclass(frozen=True)
class RecordConfig:
    """What one recorder run records and for how long.

    ``duration_s``: stop after that many seconds (None: until stopped); ``queue_max``: frames
    held for the writer (beyond, dropped and counted); ``flush_s``: the longest a received frame
    waits in the process before its bytes go to the OS; ``wait_s``: how long to wait for a
    listener at the endpoints.
    """

    session: str
    duration_s: float | None = None
    chunk_bytes: int = CHUNK_BYTES
    queue_max: int = 200_000
    flush_s: float = 0.2
    wait_s: float = 60.0

    def __post_init__(self) -> None:
        if not self.session or any(c in self.session for c in "/*$?# \t"):
            raise ValueError(
                f"record.session must be one key chunk (no '/', '*', '$', '?', '#' or blanks), "
                f"got {self.session!r}"
            )
        if self.duration_s is not None and not self.duration_s > 0.0:
            raise ValueError(f"record.duration_s must be > 0 s, got {self.duration_s}")
        if self.chunk_bytes < 1024:
            raise ValueError(f"record.chunk_bytes must be >= 1024, got {self.chunk_bytes}")
        if self.queue_max < 1:
            raise ValueError(f"record.queue_max must be >= 1, got {self.queue_max}")
        if not self.wait_s > 0.0:
            raise ValueError(f"record.wait_s must be > 0 s, got {self.wait_s}")
        if not 0.0 < self.flush_s <= 10.0:
            raise ValueError(f"record.flush_s must be in (0, 10] s, got {self.flush_s}")


def recorder_zenoh(base: ZenohConfig, listen: tuple[str, ...]) -> ZenohConfig:
    """The recorder's session. Beside peer stations: a peer connecting to ``base.connect`` and
    listening on ``listen``, so that each station, told of it by the one it meets, connects and
    sends to it directly (a peer does not relay another peer's messages to a peer; a client of
    the student would load the student's process with the teacher's stream). With a router
    (``base.mode`` client): the router's client."""
    if base.mode == "client":
        return dataclasses.replace(base, listen=())
    return dataclasses.replace(base, mode="peer", listen=listen)


class Recorder:
    """Records ``cfg.session``'s two state keys into ``out`` while it runs."""

    def __init__(self, cfg: RecordConfig, zcfg: ZenohConfig, out: Path) -> None:
        self.cfg = cfg
        self.zcfg = zcfg
        self.dropped = 0
        self._queue: queue.Queue = queue.Queue(cfg.queue_max)
        self._writer = RecordingWriter(
            Path(out),
            cfg.session,
            {"connect": " ".join(zcfg.connect), "started_unix_ns": str(time.time_ns())},
            cfg.chunk_bytes,
        )
        self._error: BaseException | None = None
        self._session = None
        self._subs: list = []
        self._watches: dict[str, PeerWatch] = {}
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)
        self._thread.start()

    def _open(self, stop: Callable[[], bool]) -> bool:
        """Open the session, retried every ``retry_ms`` while nothing listens at the endpoints
        (a client's open fails at once), for at most ``cfg.wait_s``; then subscribe. False if
        stopped first."""
        deadline = time.monotonic() + self.cfg.wait_s
        while self._session is None:
            try:
                self._session = open_session(self.zcfg, role="recorder", session=self.cfg.session)
            except TransportError:
                if time.monotonic() >= deadline:
                    raise
                if stop():
                    return False
                time.sleep(self.zcfg.retry_ms * 1e-3)
        self._subs = [
            subscribe_bytes(self._session, state_key(self.cfg.session, role), self._on(role))
            for role in ROLES
        ]
        self._watches = {r: PeerWatch(self._session, alive_key(self.cfg.session, r)) for r in ROLES}
        return True

    def _on(self, role: str) -> Callable[[bytes], None]:
        """The zenoh callback of ``role``'s key: stamp, queue, return (never blocks)."""

        def put(frame: bytes) -> None:
            try:
                self._queue.put_nowait((time.time_ns(), role, frame))
            except queue.Full:
                self.dropped += 1

        return put

    def _drain(self) -> None:
        """The writer thread: frames into the file until the end marker, flushed when idle."""
        writer, flush_s = self._writer, self.cfg.flush_s
        last_flush = time.monotonic()
        try:
            while True:
                try:
                    item = self._queue.get(timeout=flush_s)
                except queue.Empty:
                    item = ()
                if item is _STOP:
                    return
                if item:
                    writer.add(item[1], item[0], item[2])
                if time.monotonic() - last_flush >= flush_s:
                    writer.flush()
                    last_flush = time.monotonic()
        except BaseException as exc:  # a full disk: reported by close(), not lost in a thread
            self._error = exc

    def run(
        self,
        stop: Callable[[], bool],
        on_event: Callable[[str], None] = lambda _: None,
        poll_s: float = 0.05,
    ) -> dict:
        """Record until ``stop()`` is true or ``cfg.duration_s`` has passed since subscribing;
        finish the file and return :meth:`close`'s summary. ``on_event`` hears "recording"
        once subscribed, then "<role> present" / "<role> gone" from the stations' tokens."""
        t0, cpu0 = time.monotonic(), time.process_time()
        # a zenoh callback waits for the GIL until the thread holding it reaches the switch
        # interval (5 ms by default): the writer thread, busy with a backlog, would hold each
        # callback that long
        switch = sys.getswitchinterval()
        sys.setswitchinterval(_SWITCH_S)
        try:
            if self._open(stop):
                t0 = time.monotonic()
                on_event("recording")
                seen = dict.fromkeys(ROLES, False)
                duration = self.cfg.duration_s
                while not stop() and self._thread.is_alive():
                    if duration is not None and time.monotonic() - t0 >= duration:
                        break
                    for role, watch in self._watches.items():
                        if watch.alive != seen[role]:
                            seen[role] = watch.alive
                            on_event(f"{role} {'present' if seen[role] else 'gone'}")
                    time.sleep(poll_s)
        finally:
            sys.setswitchinterval(switch)
            summary = self.close()
        summary["wall_s"] = time.monotonic() - t0
        summary["cpu_s"] = time.process_time() - cpu0  # the whole process: zenoh's threads too
        return summary

    def close(self) -> dict:
        """Stop receiving, write what is queued, finish the file. The recording's figures:
        messages per role, frames dropped, file size (bytes)."""
        for sub in [*self._subs, *self._watches.values()]:
            sub.undeclare()
        self._subs, self._watches = [], {}
        if self._session is not None:
            self._session.close()
            self._session = None
        self._finish()
        if self._error is not None:
            raise RecordingError(
                f"{self._writer.path}: writing the recording failed: {self._error}"
            )
        return {
            "path": str(self._writer.path),
            "messages": dict(self._writer.counts),
            "dropped": self.dropped,
            "bytes": self._writer.path.stat().st_size,
        }

    def _finish(self) -> None:
        if self._thread.is_alive():
            self._queue.put(_STOP)  # blocks only while the queue is full: the writer drains it
            self._thread.join()
        if self._error is None:
            self._writer.close()
