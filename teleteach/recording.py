"""The link's recording as an MCAP file: written message by message, read back whole.

One channel per station (topic = the station's state key, ``message_encoding`` msgpack, no
schema: msgpack maps describe themselves), channel metadata ``role``, ``schema_version`` and
``session``, and a ``session`` Metadata record. Each message is the exact bytes the recorder
received; ``log_time`` is the receive time, ``publish_time`` the sender's ``t`` when the payload
holds one (else the receive time), ``sequence`` its ``seq`` modulo 2³². Chunks are
zstd-compressed and small, so a recorder killed mid-run loses only its last chunk.
"""

from __future__ import annotations

import io
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import msgpack
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Header, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from common.errors import ConfigError, MessageError
from common.linkauth import payload_of
from common.messages import SCHEMA_VERSION
from common.transport import ROLES, state_key

PROFILE = "teleteach"
ENCODING = "msgpack"
CHUNK_BYTES = 256 * 1024  # uncompressed; about 0.5 s of both stations at 1 kHz
_U32 = 2**32
_MAX_PAYLOAD = 4096  # bytes read for the stamps; a station's message is ~200


class RecordingError(ConfigError):
    """A recording file cannot be read (names the file and what is wrong with it)."""


def _payload(frame: bytes) -> bytes:
    """The msgpack message carried by one received frame (``common.linkauth``'s frame, not
    checked: the recording keeps the frames as they arrived; b"" for what is no frame)."""
    try:
        return payload_of(frame)
    except MessageError:
        return b""


def stamps(frame: bytes, log_time_ns: int) -> tuple[int, int]:
    """``(publish_time_ns, sequence)`` of a received frame: the sender's ``t`` (s → ns) and
    ``seq`` mod 2³², or the receive time and 0 for what is not a station message."""
    payload = _payload(frame)
    if len(payload) > _MAX_PAYLOAD:
        return log_time_ns, 0
    try:
        data = msgpack.unpackb(
            payload, raw=False, max_str_len=64, max_bin_len=64, max_array_len=16,
            max_map_len=32, max_ext_len=16,
        )  # fmt: skip
        t, seq = data["t"], data["seq"]
    except Exception:  # anything unparsable: msgpack's errors, not a map, keys missing
        return log_time_ns, 0
    if type(t) is not float or not math.isfinite(t) or not 0.0 <= t < 1e10:
        t = None
    publish = log_time_ns if t is None else int(round(t * 1e9))
    return publish, seq % _U32 if type(seq) is int and seq >= 0 else 0


class RecordingWriter:
    """An MCAP file being written: :meth:`add` one received frame, :meth:`close` to finish.

    Not thread-safe: one writer thread owns it. :meth:`flush` hands the buffered bytes to the
    OS (what a killed process still leaves on disk). ``counts``: frames added per role.
    """

    def __init__(
        self,
        path: Path,
        session: str,
        metadata: dict[str, str] | None = None,
        chunk_bytes: int = CHUNK_BYTES,
    ) -> None:
        if chunk_bytes < 1024:
            raise ValueError(f"chunk_bytes must be >= 1024, got {chunk_bytes}")
        self.path = Path(path)
        self.session = session
        self.counts = dict.fromkeys(ROLES, 0)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = self.path.open("wb")
        except OSError as exc:
            raise RecordingError(
                f"{self.path}: cannot write the recording ({exc.strerror})"
            ) from None
        self._mcap = Writer(self._fh, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._mcap.start(profile=PROFILE, library="teleteach")
        self._channels = {
            role: self._mcap.register_channel(
                topic=state_key(session, role),
                message_encoding=ENCODING,
                schema_id=0,
                metadata={
                    "role": role,
                    "schema_version": str(SCHEMA_VERSION),
                    "session": session,
                },
            )
            for role in ROLES
        }
        self._mcap.add_metadata("session", {"session": session, **(metadata or {})})
        self._fh.flush()
        self._closed = False

    def add(self, role: str, log_time_ns: int, frame: bytes) -> None:
        """One frame received from ``role``'s station at ``log_time_ns`` (Unix time, ns)."""
        publish_ns, seq = stamps(frame, log_time_ns)
        self._mcap.add_message(self._channels[role], log_time_ns, frame, publish_ns, seq)
        self.counts[role] += 1

    def flush(self) -> None:
        self._fh.flush()

    def close(self) -> None:
        """Write the last chunk and the summary (the file is then complete); idempotent."""
        if self._closed:
            return
        self._closed = True
        self._mcap.finish()
        self._fh.close()


class Recorded(NamedTuple):
    """One recorded message: receive and send time (Unix, ns), sequence, the received bytes."""

    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


@dataclass(frozen=True)
class Recording:
    """A recording read back: the session, its metadata, each station's messages in receive
    order, and whether the file was complete (False: read up to its last whole chunk)."""

    path: Path
    session: str
    metadata: dict[str, str]
    messages: dict[str, list[Recorded]]
    complete: bool


def read_recording(path: Path) -> Recording:
    """Read a recording written by :class:`RecordingWriter`, also one cut short by a crash.

    Raises :class:`RecordingError` naming the file for a missing, foreign or unreadable file.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read the recording ({exc.strerror})") from None
    try:
        records, complete = _records_indexed(raw), True
    except (McapError, ValueError, EOFError, struct.error, KeyError):
        records, complete = _records_stream(raw, path)
    return _assemble(path, records, complete)


def _records_indexed(raw: bytes) -> list:
    """Header, channels, metadata and messages of a complete file, through its summary."""
    reader = make_reader(io.BytesIO(raw))
    header = reader.get_header()
    summary = reader.get_summary()
    if summary is None:
        raise McapError("no summary")
    records: list = [header, *summary.channels.values(), *reader.iter_metadata()]
    records += [m for _, _, m in reader.iter_messages(log_time_order=False)]
    return records


def _records_stream(raw: bytes, path: Path) -> tuple[list, bool]:
    """Every record up to the first incomplete one (a file whose writer was killed)."""
    records: list = []
    try:
        for record in StreamReader(io.BytesIO(raw), record_size_limit=len(raw)).records:
            records.append(record)
    except Exception as exc:  # a cut record: the mcap reader raises many kinds; keep what came
        if not records:
            raise RecordingError(f"{path}: not an MCAP file ({type(exc).__name__})") from None
    return records, any(isinstance(r, Footer) for r in records)


def _assemble(path: Path, records: list, complete: bool) -> Recording:
    header = next((r for r in records if isinstance(r, Header)), None)
    if header is None or header.profile != PROFILE:
        found = None if header is None else header.profile
        raise RecordingError(
            f"{path}: not a teleteach recording (header profile {found!r}, expected {PROFILE!r})"
        )
    meta = next(
        (r.metadata for r in records if isinstance(r, Metadata) and r.name == "session"), None
    )
    if meta is None or "session" not in meta:
        raise RecordingError(f"{path}: no 'session' metadata record (not a teleteach recording)")
    roles = {
        r.id: r.metadata.get("role")
        for r in records
        if isinstance(r, Channel) and r.message_encoding == ENCODING
    }
    if sorted(v for v in roles.values() if v in ROLES) != sorted(ROLES):
        raise RecordingError(
            f"{path}: channels {sorted(map(str, roles.values()))} lack the roles {list(ROLES)}"
            f" with message_encoding {ENCODING!r}"
        )
    messages: dict[str, list[Recorded]] = {role: [] for role in ROLES}
    for r in records:
        if isinstance(r, Message) and roles.get(r.channel_id) in messages:
            messages[roles[r.channel_id]].append(
                Recorded(r.log_time, r.publish_time, r.sequence, bytes(r.data))
            )
    for items in messages.values():
        items.sort(key=lambda m: m.log_time_ns)  # stable: receive order within a tie
    return Recording(path, meta["session"], dict(meta), messages, complete)
