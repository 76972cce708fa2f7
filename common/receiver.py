"""The stateful validator of one peer's stream (and its figures in results.json).

:class:`Receiver` decodes each payload with :func:`common.messages.decode`, then checks its
sequence and age, counts rejections by kind and keeps one-way delay statistics
(:class:`DelayHistogram`). A message older than ``max_age_s`` is ``stale``; one that waited
more than the act-on age beyond the link's usual delay (:mod:`common.backlog`) is ``backlog``:
both are dropped, never acted upon.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from common.backlog import BacklogFilter
from common.errors import MessageError
from common.messages import CONTENT_REJECTIONS, KINDS, Message, MessageLimits, decode

#: Every rejection kind a :class:`Receiver` counts.
REJECTIONS = (*CONTENT_REJECTIONS, "duplicate", "out_of_order", "stale", "backlog")

_log = logging.getLogger("teleteach.messages")


class DelayHistogram:
    """Mean and p99 of one-way delays without storing samples: fixed 0.1 ms bins to 5 s + overflow.

    The mean is exact (running sum); p99 is the upper edge of its bin, capped at the largest delay
    seen. Negative delays (clock offset between machines) count in the first bin.
    """

    BIN_MS = 0.1
    RANGE_MS = 5000.0

    def __init__(self) -> None:
        self._bins = np.zeros(int(round(self.RANGE_MS / self.BIN_MS)) + 1, dtype=np.int64)
        self._last_bin = len(self._bins) - 1
        self.count = 0
        self._sum_ms = 0.0
        self._max_ms = -math.inf

    def add(self, delay_ms: float) -> None:
        i = min(max(int(delay_ms / self.BIN_MS), 0), self._last_bin)
        self._bins[i] += 1
        self.count += 1
        self._sum_ms += delay_ms
        if delay_ms > self._max_ms:
            self._max_ms = delay_ms

    def merge(self, other: DelayHistogram) -> None:
        """Add ``other``'s samples to this histogram (e.g. both directions of a link)."""
        self._bins += other._bins
        self.count += other.count
        self._sum_ms += other._sum_ms
        self._max_ms = max(self._max_ms, other._max_ms)

    def mean_ms(self) -> float | None:
        return self._sum_ms / self.count if self.count else None

    def max_ms(self) -> float | None:
        return self._max_ms if self.count else None

    def quantile_ms(self, q: float) -> float | None:
        if not self.count:
            return None
        rank = max(1, math.ceil(q * self.count))
        i = int(np.searchsorted(np.cumsum(self._bins), rank))
        if i == self._last_bin:  # overflow bin: no upper edge
            return self._max_ms
        return min((i + 1) * self.BIN_MS, self._max_ms)


class Receiver:
    """Validates one peer's stream: decode, then monotonic ``seq``, then age; counts rejections.

    ``act_on_age_s`` (None: no backlog check) is how much older than the usual delay a message
    may be and still be acted upon.
    """

    def __init__(
        self, expect: str, limits: MessageLimits, act_on_age_s: float | None = None
    ) -> None:
        if expect not in KINDS:
            raise ValueError(f"expect must be one of {KINDS}, got {expect!r}")
        self.expect = expect
        self.limits = limits
        self.accepted = 0
        self.counts: dict[str, int] = dict.fromkeys(REJECTIONS, 0)
        self.last: Message | None = None
        self.delays = DelayHistogram()
        self._last_seq: int | None = None
        self._warned: set[str] = set()
        self.backlog = None if act_on_age_s is None else BacklogFilter(act_on_age_s)

    def accept(self, payload: bytes, now: float) -> Message | None:
        """The validated message, or None if rejected (counted). ``now``: receiver time, s."""
        try:
            msg = decode(payload, self.expect, self.limits)
            self._check_stream(msg, now)
            self._check_backlog(msg, now)
        except MessageError as err:
            self._reject(err)
            return None
        self._last_seq = msg.seq
        self.last = msg
        self.accepted += 1
        self.delays.add((now - msg.t) * 1e3)
        return msg

    def _check_stream(self, msg: Message, now: float) -> None:
        last = self._last_seq
        if last is not None and msg.seq <= last:
            kind = "duplicate" if msg.seq == last else "out_of_order"
            raise MessageError(kind, f"seq = {msg.seq} after accepted seq {last}")
        age = now - msg.t
        if self.limits.max_age_s is not None and age > self.limits.max_age_s:
            raise MessageError(
                "stale",
                f"t = {msg.t!r} is {age:.3f} s old at receiver time "
                f"{now!r} (max_age_s={self.limits.max_age_s})",
            )
        if -age > self.limits.max_future_s:
            raise MessageError(
                "out_of_range",
                f"t = {msg.t!r} is {-age:.3f} s ahead of receiver "
                f"time {now!r} (max_future_s={self.limits.max_future_s})",
            )

    def _check_backlog(self, msg: Message, now: float) -> None:
        backlog = self.backlog
        if backlog is not None and backlog.is_backlog(now - msg.t, now):
            raise MessageError(
                "backlog",
                f"t = {msg.t!r} is {now - msg.t:.3f} s old at receiver time {now!r}, more than "
                f"act_on_age_s={backlog.act_on_s} beyond the usual {backlog.reference_s:.3f} s",
            )

    def _reject(self, err: MessageError) -> None:
        self.counts[err.kind] += 1
        if err.kind not in self._warned:
            self._warned.add(err.kind)
            _log.warning(
                "rejected a %s message (%s); further %s rejections are only counted",
                self.expect,
                err,
                err.kind,
            )

    def reset_sequence(self) -> None:
        """Forget the last seq (the peer was declared gone; a restarted peer starts again at 0)."""
        self._last_seq = None

    @property
    def received(self) -> int:
        return self.accepted + sum(self.counts.values())

    @property
    def rejected(self) -> int:
        return sum(self.counts[kind] for kind in CONTENT_REJECTIONS)

    @property
    def duplicates(self) -> int:
        return self.counts["duplicate"]

    @property
    def reordered(self) -> int:
        return self.counts["out_of_order"]

    @property
    def late(self) -> int:
        return self.counts["stale"]

    def delay_stats(self) -> dict[str, float | None]:
        """One-way delay of accepted messages (sender stamp to acceptance), ms; None if none."""
        return {
            "mean_delay_ms": self.delays.mean_ms(),
            "p99_delay_ms": self.delays.quantile_ms(0.99),
            "max_delay_ms": self.delays.max_ms(),
        }

    def stats(self) -> dict:
        """Counters and delay figures for results.json ``network``."""
        return {
            "received": self.received,
            "accepted": self.accepted,
            "rejected": self.rejected,
            "duplicates": self.duplicates,
            "reordered": self.reordered,
            "late": self.late,
            "backlog": self.counts["backlog"],
            **self.delay_stats(),
            "counts": dict(self.counts),
        }
