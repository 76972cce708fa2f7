"""One peer's stream (:class:`common.receiver.Receiver`): duplicates, order, staleness,
warnings, counters; and the one-way delay statistics."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from common.messages import (
    encode,
)
from common.receiver import REJECTIONS, DelayHistogram, Receiver
from tests.test_messages import GOOD, LIMITS, NOW, assert_one_rejection, packed, student, teacher

# --- stream checks ---------------------------------------------------------------------------


def test_duplicate_out_of_order_stale_future():
    rx = Receiver("teacher", LIMITS)
    assert rx.accept(encode(teacher(seq=5)), NOW) is not None
    assert_one_rejection(rx, encode(teacher(seq=5)), "duplicate")
    assert_one_rejection(rx, encode(teacher(seq=4)), "out_of_order")
    assert_one_rejection(rx, encode(teacher(seq=6, t=NOW - 1.5)), "stale")
    assert_one_rejection(rx, encode(teacher(seq=7, t=NOW + 1.5)), "out_of_range")
    assert rx.accept(encode(teacher(seq=9, t=NOW + 0.5)), NOW) is not None
    assert (rx.accepted, rx.duplicates, rx.reordered, rx.late, rx.rejected) == (2, 1, 1, 1, 1)
    assert rx.received == 6
    assert rx.last.seq == 9


def test_rejected_message_does_not_advance_sequence():
    rx = Receiver("teacher", LIMITS)
    rx.accept(encode(teacher(seq=1)), NOW)
    assert rx.accept(encode(teacher(seq=3, t=NOW - 5.0)), NOW) is None  # stale
    assert rx.accept(encode(teacher(seq=2)), NOW) is not None
    assert rx.last.seq == 2


def test_reset_sequence_accepts_a_restarted_peer():
    rx = Receiver("student", LIMITS)
    assert rx.accept(encode(student(seq=1000)), NOW) is not None
    assert rx.accept(encode(student(seq=0)), NOW) is None
    rx.reset_sequence()
    assert rx.accept(encode(student(seq=0)), NOW) is not None
    assert rx.last.seq == 0 and rx.accepted == 2 and rx.reordered == 1


def test_warns_once_per_kind(caplog):
    rx = Receiver("student", LIMITS)
    with caplog.at_level(logging.WARNING, logger="teleteach.messages"):
        for _ in range(5):
            rx.accept(b"garbage", NOW)
            rx.accept(packed(eta=2.0), NOW)
    assert rx.counts["malformed"] == 5 and rx.counts["out_of_range"] == 5
    assert len(caplog.records) == 2
    assert "eta" in caplog.text


def test_stats_keys():
    rx = Receiver("student", LIMITS)
    rx.accept(GOOD, NOW)
    rx.accept(GOOD, NOW)
    stats = rx.stats()
    assert stats["received"] == 2 and stats["accepted"] == 1 and stats["duplicates"] == 1
    assert set(stats) == {
        "received",
        "accepted",
        "rejected",
        "duplicates",
        "reordered",
        "late",
        "backlog",
        "mean_delay_ms",
        "p99_delay_ms",
        "max_delay_ms",
        "counts",
    }
    assert set(stats["counts"]) == set(REJECTIONS)


# --- delay statistics ------------------------------------------------------------------------


def test_delay_stats_of_known_delays():
    rx = Receiver("teacher", LIMITS)
    delays_ms = [1.0] * 980 + [20.0] * 15 + [400.0] * 5  # p99 is the 990th sample: 20 ms
    for seq, d in enumerate(delays_ms):
        assert rx.accept(encode(teacher(seq=seq, t=NOW - d / 1e3)), NOW) is not None
    stats = rx.delay_stats()
    assert stats["mean_delay_ms"] == pytest.approx(np.mean(delays_ms))
    assert abs(stats["p99_delay_ms"] - 20.0) <= DelayHistogram.BIN_MS


def test_delay_histogram_empty_overflow_and_merge():
    h = DelayHistogram()
    assert h.mean_ms() is None and h.quantile_ms(0.99) is None
    h.add(7000.0)  # beyond the histogram: the overflow bin reports the largest delay seen
    assert h.quantile_ms(0.99) == 7000.0
    other = DelayHistogram()
    for d in np.linspace(0.0, 10.0, 100):
        other.add(float(d))
    h.merge(other)
    assert h.count == 101
    assert h.mean_ms() == pytest.approx((7000.0 + np.linspace(0.0, 10.0, 100).sum()) / 101)
    assert abs(h.quantile_ms(0.5) - 5.0) <= 0.2


def test_negative_delay_counts_in_first_bin():
    h = DelayHistogram()
    h.add(-2.0)
    assert h.mean_ms() == -2.0 and h.quantile_ms(0.99) == -2.0
