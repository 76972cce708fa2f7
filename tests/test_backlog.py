"""Backlog (:mod:`common.backlog`): after a stall or a partition the queued messages arrive at
once; those older than the act-on age beyond the link's usual delay are dropped and counted."""

from __future__ import annotations

import numpy as np
import pytest

from common.backlog import BacklogFilter
from common.liveliness import LinkConfig
from common.messages import encode
from common.receiver import Receiver
from tests.test_messages import LIMITS, teacher

DT = 1e-3


def stream(f: BacklogFilter, t0: float, t1: float, delay_s: float, rng=None, jitter_s=0.0):
    """A 1 kHz stream sent over [t0, t1) and received ``delay_s`` (± jitter) later; the ages of
    the arrivals called backlog."""
    dropped = []
    for t in np.arange(t0, t1, DT):
        age = delay_s + (rng.normal(0.0, jitter_s) if rng is not None else 0.0)
        if f.is_backlog(age, t + age):
            dropped.append(age)
    return dropped


@pytest.mark.parametrize("delay_s, jitter_s", [(0.0005, 0.0), (0.35, 0.0), (0.05, 0.01)])
def test_a_steady_delay_is_never_backlog(delay_s, jitter_s):
    f = BacklogFilter(0.1)
    assert stream(f, 0.0, 5.0, delay_s, np.random.default_rng(1), jitter_s) == []
    assert f.usual_s == pytest.approx(delay_s, abs=3 * jitter_s + 1e-9)


def test_the_backlog_of_a_partition_is_dropped_and_the_fresh_messages_are_not():
    f = BacklogFilter(0.1)
    assert stream(f, 0.0, 2.0, 0.0005) == []
    # silent for 1.5 s, then TCP delivers everything sent meanwhile within 20 ms of the heal
    heal = 3.5
    sent = np.arange(2.0, heal, DT)
    arrival = heal + np.linspace(0.0, 0.02, len(sent))
    backlog = [f.is_backlog(a - s, a) for s, a in zip(sent, arrival, strict=True)]
    ages = arrival - sent
    assert all(b == (age > 0.1005) for b, age in zip(backlog, ages, strict=True))
    assert sum(backlog) > 1300
    # and the live stream after it is acted upon again at once
    assert stream(f, heal + 0.02, heal + 1.0, 0.0005) == []


def test_a_lasting_rise_of_the_delay_is_adopted_within_two_seconds_of_arrivals():
    f = BacklogFilter(0.1)
    stream(f, 0.0, 2.0, 0.001)
    t, dropped_until = 2.0, None
    while t < 6.0:
        age = 0.3  # a route change: 300 ms one way from now on
        if f.is_backlog(age, t + age):
            dropped_until = t
        t += DT
    assert dropped_until is not None and dropped_until - 2.0 < 2.0 + 2 * 0.25


def test_the_receiver_counts_backlog_apart_from_stale():
    rx = Receiver("teacher", LIMITS, LinkConfig().act_on_age_s)
    now, seq = 100.0, 0
    for _ in range(400):  # 0.4 s of a live 1 kHz stream, 1 ms old on arrival
        assert rx.accept(encode(teacher(seq=seq, t=now - 0.001)), now) is not None
        now, seq = now + DT, seq + 1
    # the receiver stalled 0.6 s: its queue holds the last 256 messages (up to 0.256 s old)
    now += 0.6
    ages = [0.256 - DT * i for i in range(256)]
    out = [rx.accept(encode(teacher(seq=seq + i, t=now - a)), now) for i, a in enumerate(ages)]
    older = sum(a > 0.001 + 0.1 + 1e-9 for a in ages)  # beyond the usual 1 ms plus 100 ms
    assert rx.counts["backlog"] == sum(m is None for m in out) == older > 100
    assert rx.stats()["backlog"] == older and rx.late == 0  # stale is the outer bound (1 s)
    assert out[-1] is not None and rx.last.seq == seq + 255


def test_act_on_age_defaults_to_the_peer_timeout_and_is_validated():
    assert LinkConfig(peer_timeout_ms=80.0).act_on_age_s == pytest.approx(0.08)
    assert LinkConfig(act_on_age_ms=40.0).act_on_age_s == pytest.approx(0.04)
    with pytest.raises(ValueError, match=r"act_on_age_ms must be in \[1, 60000\] ms.*0\.5"):
        LinkConfig(act_on_age_ms=0.5)
    with pytest.raises(ValueError, match="act_on_s must be a finite number > 0"):
        BacklogFilter(float("nan"))


def test_before_a_window_closed_the_freshest_arrival_stands_for_the_usual_delay():
    f = BacklogFilter(0.1)
    # the first drain: a queue of 256 messages filled while the station started
    assert not any(f.is_backlog(0.256 - DT * i, 10.0) for i in range(256))
    assert f.usual_s is None
    # the next drains are compared with the freshest of it (1 ms)
    assert f.is_backlog(0.2, 10.001) and not f.is_backlog(0.05, 10.002)


def test_the_receiver_drops_backlog_while_the_station_starts():
    rx = Receiver("teacher", LIMITS, 0.1)
    now = 50.0
    for i in range(3):  # the first drain, then a fresh message
        assert rx.accept(encode(teacher(seq=i, t=now - 0.2 + 0.1 * i)), now) is not None
    assert rx.accept(encode(teacher(seq=3, t=now - 0.3)), now + 0.001) is None
    assert rx.counts["backlog"] == 1 and rx.accepted == 3
