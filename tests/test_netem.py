"""Network impairment: measured statistics match the spec (parsing: ``test_netem_spec.py``)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from netem import (
    NULL,
    REORDER_HOLD_S,
    Impairment,
    parse_spec,
)

PERIOD = 1e-3  # 1 kHz
N = 20_000


def payload(i: int, size: int = 200) -> bytes:
    return struct.pack("<I", i) + bytes(size - 4)


def seq_of(p: bytes) -> int:
    return struct.unpack_from("<I", p)[0]


def run(spec: str, seed: int = 1, n: int = N, size: int = 200, drain_ticks: int = 3000, sub=1):
    """Offer n messages at 1 kHz, release every 1/sub tick (for drain_ticks more ticks), then far
    in the future. Returns [(seq, release time, offer time)] in delivery order, and the model."""
    imp = Impairment(parse_spec(spec), seed)
    out = []
    for i in range(n + drain_ticks):
        if i < n:
            imp.offer(payload(i, size), i * PERIOD)
        for k in range(sub):
            now = (i + k / sub) * PERIOD
            for p in imp.release(now):
                s = seq_of(p)
                out.append((s, now, s * PERIOD))
    late = imp.release(1e9)
    assert late == [], "drain_ticks too short for this spec"
    assert imp.pending() == 0
    return out, imp


def delays_ms(out) -> np.ndarray:
    return 1e3 * np.array([t - t0 for _, t, t0 in out])


def loss_runs(seqs: list[int], n: int) -> list[int]:
    """Lengths of the runs of missing sequence numbers in an in-order delivered sequence."""
    runs, prev = [], -1
    for s in [*seqs, n]:
        if s > prev + 1:
            runs.append(s - prev - 1)
        prev = s
    return runs


# --- delay and jitter -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("spec", "spread"),
    [("delay=50ms,jitter=10ms", 1.0), ("delay=50ms,jitter=10ms,dist=uniform", math.sqrt(3))],
)
def test_delay_and_jitter_match_the_spec_without_reordering(spec, spread):
    out, imp = run(spec)
    st = imp.stats()
    d = delays_ms(out)
    seqs = [s for s, _, _ in out]
    assert seqs == list(range(N))  # nothing lost, nothing reordered
    assert abs(d.mean() - 50.0) < 2.5
    assert abs(spread * d.std() - 10.0) < 0.5
    assert abs(st["mean_delay_ms"] - 50.0) < 2.5
    assert abs(spread * st["std_delay_ms"] - 10.0) < 0.5
    # the release ticks lag the exact delivery times by less than one tick
    assert 0.0 <= d.mean() - st["mean_delay_ms"] < 1e3 * PERIOD
    assert st["delivered"] == st["offered"] == N and st["lost"] == 0 and st["reordered"] == 0
    # sorted blocks of K = 256: where the tails fall faster than the 1 ms gap (4% at 10 ms)
    assert st["jitter_clamped"] < 0.05 * N and st["delay_clipped"] == 0
    # the delay wanders slowly (i.i.d. jitter would jump ~11 ms between messages)
    assert np.abs(np.diff(d)).mean() < 1.5


def test_jitter_has_the_configured_distribution_shape():
    # released every 0.1 ms, so the measured delays lag the exact ones by < 0.1 ms
    d_normal = delays_ms(run("delay=50ms,jitter=10ms", sub=10)[0]) - 50.0
    within_1_sigma = np.mean(np.abs(d_normal) < 10.0)
    assert abs(within_1_sigma - 0.683) < 0.02  # normal: 68.3 %; uniform would give 100 %
    assert d_normal.max() > 30.0  # normal tails beyond 3 σ exist in 20k samples
    d_uniform = delays_ms(run("delay=50ms,jitter=10ms,dist=uniform", sub=10)[0]) - 50.0
    assert d_uniform.min() > -10.0 and d_uniform.max() <= 10.1  # ± half-width
    assert d_uniform.min() < -9.9 and d_uniform.max() > 9.9
    assert abs(np.mean(np.abs(d_uniform) < 5.0) - 0.5) < 0.02  # flat density


def test_negative_total_delays_are_clipped_to_zero():
    out, imp = run("delay=1ms,jitter=5ms", drain_ticks=100)
    st = imp.stats()
    assert delays_ms(out).min() >= 0.0
    assert 0.3 * N < st["delay_clipped"] < 0.5 * N  # P(N(1, 5) < 0) = 42 %
    assert [s for s, _, _ in out] == list(range(N))


# --- loss ---------------------------------------------------------------------------------------


def test_bernoulli_loss_rate():
    out, imp = run("loss=5%", drain_ticks=1)
    st = imp.stats()
    seqs = [s for s, _, _ in out]
    measured = 1.0 - len(seqs) / N
    assert abs(measured - 0.05) < 0.01
    assert st["loss_rate"] == pytest.approx(measured) and st["lost_random"] == N - len(seqs)
    runs = loss_runs(seqs, N)
    assert st["bursts"] == len(runs)
    assert np.mean(runs) < 1.15  # Bernoulli: 1/(1 − 0.05) = 1.05


def test_gilbert_elliott_burst_loss():
    out, imp = run("loss=5%,burst=3", drain_ticks=1)
    st = imp.stats()
    seqs = [s for s, _, _ in out]
    measured = 1.0 - len(seqs) / N
    runs = loss_runs(seqs, N)
    assert seqs == sorted(seqs)
    assert abs(measured - 0.05) < 0.01
    assert abs(np.mean(runs) - 3.0) < 0.45
    assert st["loss_rate"] == pytest.approx(measured)
    assert st["bursts"] == len(runs) and st["mean_burst"] == pytest.approx(np.mean(runs))


# --- duplication and reordering -----------------------------------------------------------------


def test_duplication_rate_and_copies_right_after_the_original():
    out, imp = run("dup=1%", drain_ticks=1)
    seqs = [s for s, _, _ in out]
    repeats = [i for i in range(1, len(seqs)) if seqs[i] == seqs[i - 1]]
    assert sorted(set(seqs)) == list(range(N))
    assert len(seqs) - N == len(repeats)  # every duplicate sits right after its original
    assert abs(len(repeats) / N - 0.01) < 0.01 and len(repeats) > 0.005 * N
    assert imp.stats()["dup_rate"] == len(repeats) / N
    assert [t for s, t, _ in out if s == seqs[repeats[0]]] == [out[repeats[0]][1]] * 2


def test_reordering_rate_and_swaps_by_one():
    out, imp = run("reorder=2%", drain_ticks=1)
    seqs = [s for s, _, _ in out]
    assert sorted(seqs) == list(range(N))  # nothing lost or duplicated
    top, late = -1, []
    for k, s in enumerate(seqs):
        if s < top:
            late.append(k)
        top = max(top, s)
    assert abs(len(late) / N - 0.02) < 0.01 and len(late) > 0.01 * N
    assert all(seqs[k - 1] == seqs[k] + 1 for k in late)  # swapped with its successor only
    st = imp.stats()
    assert st["reordered"] == len(late) and st["reorder_rate"] == len(late) / N
    assert st["reorder_timeouts"] == 0


def test_held_message_without_successor_is_released_after_the_hold_time():
    cfg = parse_spec("delay=10ms,reorder=50%")
    for seed in range(100):
        imp = Impairment(cfg, seed)
        imp.offer(b"only", 0.0)
        if imp.release(0.010) == []:
            break
    else:
        pytest.fail("no seed held the first message")
    assert imp.pending() == 1
    assert imp.release(0.010 + REORDER_HOLD_S - 1e-6) == []
    assert imp.release(0.010 + REORDER_HOLD_S) == [b"only"]
    st = imp.stats()
    assert st["reorder_timeouts"] == 1 and st["reordered"] == 0 and st["delivered"] == 1


def test_a_combined_spec_never_loses_held_or_duplicated_messages():
    out, imp = run("delay=20ms,jitter=5ms,dup=5%,reorder=20%", n=5000, drain_ticks=100)
    st = imp.stats()
    assert {s for s, _, _ in out} == set(range(5000))
    assert len(out) == 5000 + st["duplicated"] and st["reordered"] > 0.15 * 5000


# --- rate limit ---------------------------------------------------------------------------------


def test_rate_at_link_capacity_serialises_without_queueing():
    out, imp = run("rate=1mbit", size=125, drain_ticks=5)  # 125 B at 1 kHz = 1 Mbit/s
    d = delays_ms(out)
    assert len(out) == N and imp.stats()["queue_drops"] == 0
    assert abs(imp.stats()["mean_delay_ms"] - 1.0) < 1e-6  # one serialisation time, exactly
    assert d.max() < 2.0 + 1e-6  # + less than one release tick


def test_rate_above_capacity_delay_grows():
    out, imp = run("rate=1mbit", size=126, drain_ticks=200)  # 0.8 % above the link rate
    st = imp.stats()
    d = delays_ms(out)
    assert st["queue_drops"] == 0 and len(out) == N
    ser = 8 * 126 / 1e6
    i = np.arange(N)
    exact = 1e3 * ((i + 1) * ser - i * PERIOD)  # 8 µs more per message: 161 ms at the end
    assert exact[-1] > 160.0
    assert np.all(d >= exact - 1e-6) and np.all(d < exact + 1e3 * PERIOD + 1e-6)


def test_rate_at_twice_capacity_tail_drops_half_and_delay_saturates():
    n = 40_000
    out, imp = run("rate=1mbit", n=n, size=250, drain_ticks=2200)  # ser. 2 ms, 1 msg/ms
    st = imp.stats()
    assert abs(st["queue_drops"] / n - 0.5) < 0.05
    assert st["lost_random"] == 0 and st["lost"] == st["queue_drops"] == n - len(out)
    d = delays_ms(out)
    saturated = 1000 * 2.0  # limit · serialisation time, ms
    assert abs(d[len(d) // 2 :].mean() - saturated) < 0.01 * saturated
    assert d.max() <= saturated + 2.0
    seqs = [s for s, _, _ in out]
    assert seqs == sorted(seqs)
    # once the queue is full, every other message is dropped
    tail = {s for s in seqs if s >= n // 2}
    assert abs(len(tail) / (n // 2) - 0.5) < 0.01


def test_limit_sets_the_queue_length():
    out, imp = run("rate=1mbit,limit=10", n=2000, size=250, drain_ticks=50)
    assert delays_ms(out).max() <= 10 * 2.0 + 2.0
    assert abs(imp.stats()["queue_drops"] / 2000 - 0.5) < 0.01


# --- determinism and the null config ------------------------------------------------------------

FULL = "delay=20ms,jitter=5ms,loss=5%,burst=3,dup=1%,reorder=2%,rate=10mbit"


def test_same_seed_same_events_other_seed_other_events():
    a, _ = run(FULL, seed=7, n=5000, drain_ticks=100)
    b, _ = run(FULL, seed=7, n=5000, drain_ticks=100)
    c, _ = run(FULL, seed=8, n=5000, drain_ticks=100)
    assert a == b
    assert [s for s, _, _ in a] != [s for s, _, _ in c]
    assert [t for _, t, _ in a] != [t for _, t, _ in c]


def test_exact_delivery_times_are_reproducible():
    def times(seed):
        imp = Impairment(parse_spec(FULL), seed)
        for i in range(3000):
            imp.offer(payload(i), i * PERIOD)
        return [imp.release(k * 1e-4) for k in range(40_000)]

    assert times(3) == times(3) != times(4)


def test_switching_one_impairment_on_keeps_the_others_draws():
    lost_a = set(range(N)) - {s for s, _, _ in run("loss=5%,burst=3", drain_ticks=1)[0]}
    lost_b = set(range(N)) - {s for s, _, _ in run("loss=5%,burst=3,dup=1%", drain_ticks=1)[0]}
    assert lost_a == lost_b


def test_null_config_delivers_everything_at_once_unchanged_in_order():
    imp = Impairment(parse_spec("none"), 0)
    msgs = [payload(i, 50 + i) for i in range(100)]
    for p in msgs:
        imp.offer(p, 5.0)
    assert imp.pending() == 100
    assert imp.release(5.0) == msgs
    assert imp.pending() == 0 and imp.release(1e9) == []
    st = imp.stats()
    assert st["delivered"] == 100 and st["mean_delay_ms"] == 0.0 and st["lost"] == 0


def test_offer_time_must_not_go_back():
    imp = Impairment(NULL, 0)
    imp.offer(b"a", 1.0)
    with pytest.raises(ValueError, match="went back"):
        imp.offer(b"b", 0.5)
