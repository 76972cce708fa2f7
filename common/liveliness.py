"""Peer presence from the stream of valid messages: present, gone, back.

The peer is *present* while its last valid message is younger than ``timeout_s``; a transport
that offers liveliness tokens (Zenoh) can also report a vanished peer sooner. Pure: time is
passed in.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class LinkConfig:
    peer_timeout_ms: float = 100.0  # no valid message for this long: the peer is gone
    resume_ramp_s: float = 0.5  # when the peer is (back) there, couple to it over this time
    # First-order hold: the peer's last position is carried forward to now with its velocity,
    # for at most this long (tick quantisation and scheduling jitter of a fast link; never a
    # long delay).
    foh_max_ms: float = 5.0
    # A message that waited longer than this beyond the link's usual delay (a stalled receiver's
    # queue, a partition's TCP backlog) is dropped as backlog, never acted upon. None: the peer
    # timeout, as a message that late belongs to a time the peer already counted as gone.
    act_on_age_ms: float | None = None

    def __post_init__(self) -> None:
        if not 1.0 <= self.peer_timeout_ms <= 60_000.0:
            raise ValueError(
                f"peer_timeout_ms must be in [1, 60000] ms, got {self.peer_timeout_ms}"
            )
        if not 0.0 <= self.foh_max_ms <= 20.0:
            raise ValueError(f"foh_max_ms must be in [0, 20] ms, got {self.foh_max_ms}")
        if not 0.0 <= self.resume_ramp_s <= 10.0:
            raise ValueError(f"resume_ramp_s must be in [0, 10] s, got {self.resume_ramp_s}")
        act = self.act_on_age_ms
        if act is not None and not (isinstance(act, int | float) and 1.0 <= act <= 60_000.0):
            raise ValueError(f"act_on_age_ms must be in [1, 60000] ms or unset, got {act!r}")

    @property
    def act_on_age_s(self) -> float:
        """The act-on age in s (the peer timeout unless set)."""
        ms = self.peer_timeout_ms if self.act_on_age_ms is None else self.act_on_age_ms
        return 1e-3 * ms


@dataclass
class PeerMonitor:
    timeout_s: float
    present: bool = False
    last_valid_s: float = float("-inf")
    since_s: float = float("nan")  # when the current present/gone state began
    events: list[tuple[float, str]] = field(default_factory=list)
    _token_seen: bool = False

    def on_valid(self, now: float) -> None:
        """A valid message from the peer was accepted at ``now``."""
        self.last_valid_s = now

    def update(self, now: float, token_alive: bool | None = None) -> str | None:
        """Re-evaluate presence at ``now``; returns ``"present"`` or ``"lost"`` on a change."""
        if token_alive:
            self._token_seen = True
        elif token_alive is False and self._token_seen:  # a token that was there vanished
            self._token_seen = False
            self.last_valid_s = float("-inf")  # only a message after this brings the peer back
        alive = now - self.last_valid_s <= self.timeout_s
        if alive == self.present:
            return None
        self.present = alive
        self.since_s = now
        event = "present" if alive else "lost"
        self.events.append((now, event))
        return event
