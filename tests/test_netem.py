"""Network impairment: measured statistics match the spec; parsing names bad fields."""

from __future__ import annotations

import math
import re
import struct

import numpy as np
import pytest

from common.errors import ConfigError
from netem import (
    NULL,
    REORDER_HOLD_S,
    Impairment,
    NetemConfig,
    NetemError,
    NetemProfile,
    from_table,
    parse_profile,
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


# --- the spec -----------------------------------------------------------------------------------


def test_parse_full_spec():
    cfg = parse_spec("delay=50ms,jitter=10ms,loss=5%,burst=4,dup=1%,reorder=2%,rate=1mbit,seed=3")
    assert cfg == NetemConfig(
        delay_ms=50.0,
        jitter_ms=10.0,
        loss=0.05,
        burst=4.0,
        dup=0.01,
        reorder=0.02,
        rate_bps=1e6,
        seed=3,
    )
    assert not cfg.is_null


@pytest.mark.parametrize(
    ("text", "field", "value"),
    [
        ("delay=0.05s", "delay_ms", 50.0),
        ("delay=500us", "delay_ms", 0.5),
        ("delay=50", "delay_ms", 50.0),
        ("Delay = 2 msec", "delay_ms", 2.0),
        ("jitter=1.5e3us", "jitter_ms", 1.5),
        ("loss=0.05", "loss", 0.05),
        ("loss=0.5%", "loss", 0.005),
        ("dup=100%", "dup", 1.0),
        ("rate=100kbit", "rate_bps", 1e5),
        ("rate=1Gbit", "rate_bps", 1e9),
        ("rate=1mbps", "rate_bps", 8e6),  # tc: bytes per second
        ("rate=2kbps", "rate_bps", 16e3),
        ("rate=9600", "rate_bps", 9600.0),
        ("rate=9600bit", "rate_bps", 9600.0),
        ("rate=1mbit,limit=500", "limit", 500),
        ("jitter=1ms,dist=uniform", "dist", "uniform"),
        ("seed=0", "seed", 0),
    ],
)
def test_parse_units(text, field, value):
    assert getattr(parse_spec(text), field) == pytest.approx(value)


@pytest.mark.parametrize("text", ["", "  ", "none", "OFF", "None"])
def test_null_words(text):
    cfg = parse_spec(text)
    assert cfg == NULL and cfg.is_null


def test_to_dict_and_to_spec_round_trip():
    cfg = parse_spec(FULL + ",dist=uniform,limit=50,seed=9")
    assert list(cfg.to_dict()) == [
        "delay_ms",
        "jitter_ms",
        "dist",
        "loss",
        "burst",
        "dup",
        "reorder",
        "rate_bps",
        "limit",
        "seed",
    ]
    assert parse_spec(cfg.to_spec()) == cfg
    assert from_table(cfg.to_dict()) == cfg
    assert from_table(NULL.to_dict()) == NULL
    assert cfg.to_spec() == (
        "delay=20ms,jitter=5ms,dist=uniform,loss=5%,burst=3,dup=1%,reorder=2%,rate=10mbit,"
        "limit=50,seed=9"
    )
    assert NULL.to_spec() == "none"
    assert NetemConfig(seed=3).is_null  # a seed alone impairs nothing


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("delay=-5ms", ["netem.delay", "'-5ms'"]),
        ("loss=150%", ["netem.loss", "'150%'"]),
        ("loss=100%", ["netem.loss", "'100%'"]),
        ("loss=5", ["netem.loss", "'5'", "use 5% or 0.05"]),
        ("dup=2", ["netem.dup", "use 5% or 0.05"]),
        ("loss=5x", ["netem.loss", "'5x'", "unit"]),
        ("latency=5ms", ["latency", "unknown key", "delay", "jitter", "reorder"]),
        ("delay=5parsecs", ["netem.delay", "'5parsecs'", "unit"]),
        ("delay=abc", ["netem.delay", "'abc'", "number"]),
        ("delay=", ["netem.delay", "''"]),
        ("jitter=inf", ["netem.jitter", "'inf'"]),
        ("delay50ms", ["'delay50ms'", "key=value"]),
        ("delay=5ms,delay=6ms", ["netem.delay", "twice", "'5ms'", "'6ms'"]),
        ("jitter=1ms,dist=pareto", ["netem.dist", "'pareto'", "normal", "uniform"]),
        ("loss=5%,burst=0.5", ["netem.burst", "'0.5'"]),
        ("loss=5%,burst=3pkt", ["netem.burst", "'3pkt'"]),
        ("burst=3", ["netem.burst", "loss"]),
        ("loss=60%,burst=1", ["netem.loss", "burst"]),
        ("rate=1mbits", ["netem.rate", "'1mbits'", "unit"]),
        ("rate=0bit", ["netem.rate", "'0bit'"]),
        ("rate=1mbit,limit=0", ["netem.limit", "'0'"]),
        ("rate=1mbit,limit=1.5", ["netem.limit", "'1.5'", "integer"]),
        ("seed=-1", ["netem.seed", "'-1'"]),
        ("reorder=60%", ["netem.reorder", "'60%'"]),
    ],
)
def test_bad_specs_name_the_field_and_value(text, needles):
    with pytest.raises(NetemError) as info:
        parse_spec(text)
    for needle in needles:
        assert needle in str(info.value)
    assert isinstance(info.value, ConfigError)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"delay_ms": -1.0}, "delay_ms"),
        ({"jitter_ms": math.nan}, "jitter_ms"),
        ({"delay_ms": math.inf}, "delay_ms"),
        ({"loss": 1.0}, "loss"),
        ({"dup": -0.1}, "dup"),
        ({"dist": "gamma"}, "dist"),
        ({"limit": True}, "limit"),
        ({"rate_bps": 0.0}, "rate_bps"),
        ({"loss": 0.1, "burst": 0.9}, "burst"),
    ],
)
def test_config_validates_itself(kwargs, needle):
    with pytest.raises(NetemError, match=needle):
        NetemConfig(**kwargs)


# --- TOML tables and profiles -------------------------------------------------------------------


def test_from_table_numbers_and_strings():
    assert from_table({"delay": "50ms", "loss": "5%", "rate": "1mbit"}) == NetemConfig(
        delay_ms=50.0, loss=0.05, rate_bps=1e6
    )
    assert from_table({"delay_ms": 50, "jitter": 2, "loss": 0.05, "rate_bps": 1e6}) == (
        NetemConfig(delay_ms=50.0, jitter_ms=2.0, loss=0.05, rate_bps=1e6)
    )
    assert from_table({"limit": 5, "rate": 1000, "seed": 2}).limit == 5
    assert from_table({}) == NULL


@pytest.mark.parametrize(
    ("table", "needles"),
    [
        ({"latency": "5ms"}, ["to_student.latency", "unknown key", "delay_ms"]),
        ({"delay": "5ms", "delay_ms": 5}, ["to_student.delay_ms", "to_student.delay"]),
        ({"delay_ms": "50ms"}, ["to_student.delay_ms", "'50ms'", "number"]),
        ({"loss": 5}, ["to_student.loss", "5", "0.05"]),
        ({"loss": True}, ["to_student.loss", "True"]),
        ({"delay": -3}, ["to_student.delay", "-3"]),
        ({"dist": 1}, ["to_student.dist"]),
        ({"limit": 2.5}, ["to_student.limit", "2.5"]),
        ({"loss": 0.05, "burst": 0.5}, ["to_student.burst", "0.5"]),
    ],
)
def test_from_table_errors_name_where_and_key(table, needles):
    with pytest.raises(NetemError) as info:
        from_table(table, "to_student")
    for needle in needles:
        assert needle in str(info.value)


def test_profile_one_spec_for_both_directions():
    prof = parse_profile(" delay=50ms, loss=5% ")
    assert prof.to_student == prof.to_teacher == NetemConfig(delay_ms=50.0, loss=0.05)
    assert prof.label == "delay=50ms,loss=5%"
    assert parse_profile("none") == NetemProfile(NULL, NULL, "none")
    assert parse_profile("").is_null


def test_profile_two_directions():
    prof = parse_profile("delay=50ms | delay=5ms")
    assert prof.to_student.delay_ms == 50.0 and prof.to_teacher.delay_ms == 5.0
    assert prof.label == "delay=50ms | delay=5ms"
    one_way = parse_profile("loss=2% | none")
    assert one_way.to_teacher.is_null and one_way.label == "loss=2% | none"
    assert parse_profile(one_way.label) == one_way
    assert parse_profile("delay=1ms | delay=1ms").label == "delay=1ms"
    assert set(prof.to_dict()) == {"label", "to_student", "to_teacher"}


def test_profile_errors_name_the_direction():
    with pytest.raises(NetemError, match=r"to_teacher\.delay.*'-1ms'"):
        parse_profile("delay=5ms | delay=-1ms")
    with pytest.raises(NetemError, match=re.escape("at most one '|'")):
        parse_profile("delay=1ms | delay=2ms | delay=3ms")


def test_profile_from_toml_tables(tmp_path):
    path = tmp_path / "wan.toml"
    path.write_text('label = "WAN"\n[to_student]\ndelay = "50ms"\nloss = "5%"\nburst = 3\n')
    prof = parse_profile(str(path))
    assert prof.to_student == NetemConfig(delay_ms=50.0, loss=0.05, burst=3.0)
    assert prof.to_teacher == NULL and prof.label == "WAN"
    path.write_text("[to_student]\ndelay_ms = 50\n[to_teacher]\ndelay_ms = 5\n")
    prof = parse_profile(str(path))
    assert (prof.to_student.delay_ms, prof.to_teacher.delay_ms) == (50.0, 5.0)
    assert prof.label == "delay=50ms | delay=5ms"
    path.write_text('to_teacher = "loss=1%"\n')
    prof = parse_profile(str(path))
    assert prof.to_student == NULL and prof.to_teacher == NetemConfig(loss=0.01)


def test_profile_from_flat_toml(tmp_path):
    path = tmp_path / "lossy.toml"
    path.write_text('delay = "20ms"\njitter_ms = 4\ndist = "uniform"\nloss = 0.01\n')
    prof = parse_profile(str(path))
    assert prof.to_student == prof.to_teacher == NetemConfig(20.0, 4.0, "uniform", 0.01)
    assert prof.label == "delay=20ms,jitter=4ms,dist=uniform,loss=1%"


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("delay = [", ["bad.toml", "TOML"]),
        ("[to_teacher]\nlatency = 3\n", ["bad.toml", "to_teacher.latency", "unknown key"]),
        ('delay = "5ms"\n[to_student]\nloss = 0.1\n', ["bad.toml", "delay", "top-level"]),
        ("label = 3\n", ["bad.toml", "label"]),
        ("[to_student]\nloss = 5\n", ["bad.toml", "to_student.loss"]),
    ],
)
def test_bad_toml_profiles_name_the_file(tmp_path, text, needles):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(NetemError) as info:
        parse_profile(str(path))
    for needle in needles:
        assert needle in str(info.value)


def test_missing_toml_profile_names_the_file(tmp_path):
    with pytest.raises(NetemError, match="nothere.toml"):
        parse_profile(str(tmp_path / "nothere.toml"))
