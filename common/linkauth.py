"""The authenticated frame around every wire message (pure: bytes in, bytes out).

::

    frame = VER(1) | EPOCH(8) | CTR(8) | payload | TAG(16)
    TAG   = HMAC-SHA256(k_dir, VER | EPOCH | CTR | payload)[:16]
    k_dir = HKDF-SHA256(master, salt = session name, info = "teleteach/v1/<sender>->peer")

EPOCH is random per sender start, CTR counts the sender's frames from 0. The receiver checks
the tag (constant time) before anything reads the payload, then the replay state: in the
current epoch the counter must rise; a retired epoch is refused; an epoch never seen is a
restarted sender, which retires the current one. Each direction has its own key, so a frame
reflected back to its sender fails its tag, and so does one from another session.

With ``session.key`` (``--tls``) the frame authenticates its sender. Without it the master is
:data:`NO_KEY`, known to all: the tag then only separates sessions and catches corruption, and
the epoch and replay handling stay the same in every mode.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import struct
from collections import deque

from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

from common.errors import MessageError

VERSION = 1
HEADER = struct.Struct(">BQQ")  # VER, EPOCH, CTR
TAG_BYTES = 16
OVERHEAD = HEADER.size + TAG_BYTES  # bytes a frame adds to its payload (33)
NO_KEY = bytes(32)  # the master key of a session without session.key: not a secret
AUTH_REJECTIONS = ("auth_failed", "replayed")
RETIRED_MAX = 1024  # epochs remembered as ended (a bound on memory, not on restarts)
_U64 = 1 << 64


def direction_key(master: bytes | None, session: str, sender: str) -> bytes:
    """The 32-byte key of the frames ``sender`` seals in ``session`` (``master`` None: no key)."""
    return HKDF(
        algorithm=hashes.SHA256(),
        length=32,
        salt=session.encode(),
        info=f"teleteach/v1/{sender}->peer".encode(),
    ).derive(NO_KEY if master is None else master)


class Sealer:
    """Frames one sender's payloads: a fresh random epoch, the counter from 0."""

    def __init__(self, key: bytes, epoch: int | None = None) -> None:
        self.epoch = secrets.randbits(64) if epoch is None else epoch
        if not 0 <= self.epoch < _U64:
            raise ValueError(f"epoch must be in [0, 2**64), got {self.epoch!r}")
        self.counter = 0  # of the next frame
        self._mac = hmac.new(key, digestmod=hashlib.sha256)

    def seal(self, payload: bytes) -> bytes:
        body = HEADER.pack(VERSION, self.epoch, self.counter) + payload
        self.counter += 1
        mac = self._mac.copy()
        mac.update(body)
        return body + mac.digest()[:TAG_BYTES]


class Opener:
    """Checks one sender's frames and keeps its replay state (never reset while it lives).

    ``epoch`` is the sender's current epoch (None before the first frame); it changes when the
    sender restarts. :meth:`open` raises :class:`MessageError` of kind ``auth_failed`` (bad
    tag, length or version) or ``replayed`` (a counter not above the epoch's last, a retired
    epoch).
    """

    def __init__(self, key: bytes) -> None:
        self._mac = hmac.new(key, digestmod=hashlib.sha256)
        self.epoch: int | None = None
        self.last = -1  # counter of the last frame opened in the current epoch
        self.retired: set[int] = set()
        self._retired_order: deque[int] = deque()

    def open(self, frame: bytes) -> bytes:
        """The payload of ``frame``, verified and fresh; raises :class:`MessageError`."""
        if len(frame) < OVERHEAD:
            raise MessageError("auth_failed", f"{len(frame)} bytes, a frame has ≥ {OVERHEAD}")
        body, tag = frame[:-TAG_BYTES], frame[-TAG_BYTES:]
        mac = self._mac.copy()
        mac.update(body)
        if not hmac.compare_digest(mac.digest()[:TAG_BYTES], tag):
            raise MessageError("auth_failed", "the tag does not match (forged, corrupt, foreign)")
        version, epoch, counter = HEADER.unpack_from(body)
        if version != VERSION:
            raise MessageError("auth_failed", f"frame version {version}, expected {VERSION}")
        if epoch == self.epoch:
            if counter <= self.last:
                raise MessageError(
                    "replayed", f"counter {counter} after {self.last} in epoch {epoch:#x}"
                )
        elif epoch in self.retired:
            raise MessageError("replayed", f"epoch {epoch:#x} ended (the sender restarted)")
        else:  # a sender never seen, or the current one restarted
            if self.epoch is not None:
                self._retire(self.epoch)
            self.epoch = epoch
        self.last = counter
        return body[HEADER.size :]

    def _retire(self, epoch: int) -> None:
        self.retired.add(epoch)
        self._retired_order.append(epoch)
        if len(self._retired_order) > RETIRED_MAX:
            self.retired.discard(self._retired_order.popleft())


def payload_of(frame: bytes) -> bytes:
    """The payload of a frame without checking it (for tools that log verified frames)."""
    if len(frame) < OVERHEAD:
        raise MessageError("auth_failed", f"{len(frame)} bytes, a frame has ≥ {OVERHEAD}")
    return frame[HEADER.size : -TAG_BYTES]


class LinkAuth:
    """One station's two directions: seals what ``role`` sends, opens what its peer sends."""

    def __init__(self, role: str, peer: str, session: str, master: bytes | None) -> None:
        self.sealer = Sealer(direction_key(master, session, role))
        self.opener = Opener(direction_key(master, session, peer))
        self.authenticated = master is not None  # False: integrity only (see the module doc)
