"""The transport interface of the stations, and the in-memory bus for ``--transport inproc``.

A transport moves opaque byte payloads between the two stations of one session. It knows nothing of
message contents (that is :mod:`common.messages`) nor of impairment (that is :mod:`netem`).
"""

from __future__ import annotations

from collections import deque
from typing import Protocol

ROLES = ("teacher", "student")


def peer_of(role: str) -> str:
    """The other station's role."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")
    return ROLES[1 - ROLES.index(role)]


def state_key(session: str, role: str) -> str:
    """Zenoh key expression of a station's state topic."""
    return f"teleteach/{session}/{role}/state"


def alive_key(session: str, role: str) -> str:
    """Zenoh key expression of a station's liveliness token."""
    return f"teleteach/{session}/{role}/alive"


class Transport(Protocol):
    """One station's end of the link. ``session_name`` and ``session_key`` (None: no key) key
    the frames of the messages (:mod:`common.linkauth`)."""

    session_name: str
    session_key: bytes | None

    def publish(self, payload: bytes) -> None:
        """Send this station's state (non-blocking)."""

    def drain(self) -> list[bytes]:
        """All payloads received from the peer since the last call, oldest first (non-blocking)."""

    def peer_token_alive(self) -> bool | None:
        """Whether the peer's liveliness token is present; None if the transport has no tokens."""

    def close(self) -> None:
        """Release the link."""


class InprocBus:
    """An in-memory bus joining one teacher and one student end in the same process.

    A published payload is in flight until :meth:`flush`, which the lockstep runner calls once
    after both stations have stepped: each direction then carries a one-tick latency, the same for
    both stations whatever order they are stepped in. ``connected`` can be cleared to emulate a cut
    link (for liveliness tests): payloads published while it is clear are lost. ``session``
    names the session the frames are keyed by (no session key).
    """

    def __init__(self, session: str = "inproc") -> None:
        self.session = session
        self._boxes: dict[str, deque[bytes]] = {role: deque() for role in ROLES}
        self._in_flight: list[tuple[str, bytes]] = []
        self.connected = True

    def flush(self) -> None:
        """Deliver everything published since the last flush."""
        for to_role, payload in self._in_flight:
            self._boxes[to_role].append(payload)
        self._in_flight.clear()

    def end(self, role: str) -> InprocEnd:
        peer_of(role)  # validates the role
        return InprocEnd(self, role)

    def _deliver(self, to_role: str, payload: bytes) -> None:
        if self.connected:
            self._in_flight.append((to_role, payload))

    def _take(self, role: str) -> list[bytes]:
        box = self._boxes[role]
        out = list(box)
        box.clear()
        return out


class InprocEnd:
    """One station's end of an :class:`InprocBus`."""

    def __init__(self, bus: InprocBus, role: str) -> None:
        self._bus = bus
        self.role = role
        self._peer = peer_of(role)
        self.session_name = bus.session
        self.session_key: bytes | None = None

    def publish(self, payload: bytes) -> None:
        self._bus._deliver(self._peer, bytes(payload))

    def drain(self) -> list[bytes]:
        return self._bus._take(self.role)

    def peer_token_alive(self) -> bool | None:
        return None

    def close(self) -> None:
        pass
