"""Wire messages: round trips, every rejection kind, counters, delay statistics."""

from __future__ import annotations

import logging
import math

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common.errors import MessageError
from common.messages import (
    CONTENT_REJECTIONS,
    SCHEMA_VERSION,
    MessageLimits,
    StudentState,
    TeacherState,
    decode,
    encode,
)
from common.receiver import REJECTIONS, DelayHistogram, Receiver

LIMITS = MessageLimits()
NOW = 100.0  # receiver time, s


def teacher(seq: int = 0, t: float = NOW - 0.01, **changes) -> TeacherState:
    values = dict(
        seq=seq,
        t=t,
        x=np.array([0.45, 0.0, 0.1]),
        xd=np.array([0.1, -0.2, 0.0]),
        f_h=np.array([1.0, 2.0, -12.0]),
        e_in=0.5,
        e_out=0.25,
        e_in_f=0.75,
    )
    return TeacherState(**{**values, **changes})


def student(seq: int = 0, t: float = NOW - 0.01, **changes) -> StudentState:
    values = dict(
        seq=seq,
        t=t,
        x=np.array([0.45, 0.0, 0.1]),
        xd=np.array([0.1, -0.2, 0.0]),
        f_ext=np.array([0.0, 0.5, -12.0]),
        eta=0.3,
        x_ref=np.array([0.5, 0.0, 0.1]),
        f_ref=np.array([0.0, 0.0, -11.0]),
        omega=2.4,
        e_in=0.0,
        e_out=1.5,
    )
    return StudentState(**{**values, **changes})


def raw_map(msg) -> dict:
    """The decoded msgpack map of a valid message, to perturb."""
    return msgpack.unpackb(encode(msg))


def packed(**changes) -> bytes:
    """A student payload with some map entries replaced (a value of ... deletes the entry)."""
    data = raw_map(student())
    for key, value in changes.items():
        if value is ...:
            del data[key]
        else:
            data[key] = value
    return msgpack.packb(data)


def counters(rx: Receiver) -> tuple:
    return rx.accepted, tuple(rx.counts[k] for k in REJECTIONS)


def assert_one_rejection(rx: Receiver, payload: bytes, kind: str, now: float = NOW) -> None:
    accepted, before = rx.accepted, dict(rx.counts)
    assert rx.accept(payload, now) is None
    assert rx.accepted == accepted
    assert rx.counts == {**before, kind: before[kind] + 1}


# --- round trips -----------------------------------------------------------------------------


@pytest.mark.parametrize("msg", [teacher(seq=7), student(seq=2**63 - 1)])
def test_round_trip(msg):
    kind = "teacher" if isinstance(msg, TeacherState) else "student"
    out = decode(encode(msg), kind, LIMITS)
    assert type(out) is type(msg)
    assert out == msg
    assert out.x.dtype == np.float64 and out.x.shape == (3,)
    assert not out.x.flags.writeable


def test_wire_keys_are_the_field_names_plus_version_and_kind():
    data = raw_map(teacher())
    assert data["v"] == SCHEMA_VERSION and data["k"] == "teacher"
    assert set(data) == {"v", "k", "seq", "t", "x", "xd", "f_h", "e_in", "e_out", "e_in_f"}
    assert set(raw_map(student())) == {
        "v",
        "k",
        "seq",
        "t",
        "x",
        "xd",
        "f_ext",
        "eta",
        "x_ref",
        "f_ref",
        "omega",
        "e_in",
        "e_out",
    }


def test_ints_accepted_for_float_fields():
    out = decode(packed(t=99, x=[0, 1, 2], eta=1), "student", LIMITS)
    assert out.t == 99.0 and type(out.t) is float and out.eta == 1.0
    assert out.x.tolist() == [0.0, 1.0, 2.0]


def test_limits_inclusive():
    out = decode(packed(x=[3.0, -3.0, 0.0], eta=0.0, omega=100.0, e_in=1e9), "student", LIMITS)
    assert out.omega == 100.0


# --- each rejection kind, with the field named in the detail ---------------------------------

GOOD = encode(student())

CONTENT_CASES = [
    ("truncated", GOOD[:-3], "malformed", "msgpack"),
    ("garbage", b"\xc1\x00garbage", "malformed", "msgpack"),
    ("trailing bytes", GOOD + b"\x00", "malformed", "msgpack"),
    ("empty", b"", "malformed", "msgpack"),
    ("not a map", msgpack.packb([1, 2, 3]), "malformed", "map"),
    ("non-string key", msgpack.packb({**raw_map(student()), b"x2": 1}), "malformed", "keys"),
    ("too long", GOOD + b"\x00" * 5000, "malformed", "max_bytes"),
    ("wrong version", packed(v=SCHEMA_VERSION + 1), "version", "v"),
    ("bool version", packed(v=True), "version", "v"),
    ("missing version", packed(v=...), "version", "v"),
    ("missing field", packed(omega=...), "schema", "omega"),
    ("unknown field", packed(extra=1.0), "schema", "extra"),
    ("wrong kind", encode(teacher()), "schema", "k"),
    ("missing kind", packed(k=...), "schema", "k"),
    ("bool in a float field", packed(eta=True), "wrong_type", "eta"),
    ("string in a float field", packed(t="1.0"), "wrong_type", "t"),
    ("string in a vector", packed(xd=[0.0, "a", 0.0]), "wrong_type", "xd[1]"),
    ("vector not a list", packed(x={"a": 1}), "wrong_type", "x"),
    ("nested vector", packed(f_ref=[[0.0], 0.0, 0.0]), "wrong_type", "f_ref[0]"),
    ("float seq", packed(seq=1.0), "wrong_type", "seq"),
    ("bool seq", packed(seq=False), "wrong_type", "seq"),
    ("negative seq", packed(seq=-1), "wrong_type", "seq"),
    ("huge seq", packed(seq=2**63), "wrong_type", "seq"),
    ("ext type", packed(omega=msgpack.ExtType(5, b"ab")), "wrong_type", "omega"),
    ("vector of 2", packed(x=[0.0, 0.0]), "wrong_length", "x"),
    ("vector of 4", packed(f_ext=[0.0, 0.0, 0.0, 0.0]), "wrong_length", "f_ext"),
    ("nan", packed(x_ref=[0.0, math.nan, 0.0]), "non_finite", "x_ref[1]"),
    ("inf", packed(omega=math.inf), "non_finite", "omega"),
    ("-inf in vector", packed(f_ext=[0.0, 0.0, -math.inf]), "non_finite", "f_ext[2]"),
    ("nan time", packed(t=math.nan), "non_finite", "t"),
    ("position", packed(x=[0.0, 3.5, 0.0]), "out_of_range", "x[1]"),
    ("velocity", packed(xd=[-10.5, 0.0, 0.0]), "out_of_range", "xd[0]"),
    ("force", packed(f_ext=[0.0, 0.0, -1000.5]), "out_of_range", "f_ext[2]"),
    ("eta above 1", packed(eta=1.01), "out_of_range", "eta"),
    ("eta below 0", packed(eta=-0.01), "out_of_range", "eta"),
    ("omega negative", packed(omega=-0.1), "out_of_range", "omega"),
    ("omega too high", packed(omega=101.0), "out_of_range", "omega"),
    ("negative energy", packed(e_in=-1e-9), "out_of_range", "e_in"),
    ("energy too high", packed(e_out=2e9), "out_of_range", "e_out"),
]


@pytest.mark.parametrize(
    ("case", "payload", "kind", "field"), CONTENT_CASES, ids=[c[0] for c in CONTENT_CASES]
)
def test_decode_rejects(case, payload, kind, field):
    with pytest.raises(MessageError) as info:
        decode(payload, "student", LIMITS)
    assert info.value.kind == kind
    assert field in info.value.detail


@pytest.mark.parametrize(
    ("case", "payload", "kind", "field"), CONTENT_CASES, ids=[c[0] for c in CONTENT_CASES]
)
def test_receiver_counts_one_rejection(case, payload, kind, field):
    rx = Receiver("student", LIMITS)
    assert_one_rejection(rx, payload, kind)
    assert rx.rejected == 1 and rx.received == 1 and rx.last is None


def test_detail_names_the_bad_value():
    with pytest.raises(MessageError, match=r"x\[1\] = 3\.5 outside \[-3\.0, 3\.0\]"):
        decode(packed(x=[0.0, 3.5, 0.0]), "student", LIMITS)
    with pytest.raises(MessageError, match=rf"v = 1 \(int\), expected {SCHEMA_VERSION}"):
        decode(packed(v=1), "student", LIMITS)  # the schema before the force channel's e_in_f


def test_not_bytes_is_malformed():
    with pytest.raises(MessageError) as info:
        decode("a string", "student", LIMITS)  # type: ignore[arg-type]
    assert info.value.kind == "malformed" and "str" in info.value.detail


def test_decode_rejects_unknown_expect():
    with pytest.raises(ValueError, match="expect"):
        decode(GOOD, "robot", LIMITS)
    with pytest.raises(ValueError, match="expect"):
        Receiver("robot", LIMITS)


def test_limits_are_configurable():
    tight = MessageLimits(max_force_n=10.0)
    with pytest.raises(MessageError, match=r"f_ext\[2\]") as info:
        decode(GOOD, "student", tight)
    assert info.value.kind == "out_of_range"


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("max_bytes", 0),
        ("max_bytes", 1.5),
        ("max_position_m", -1.0),
        ("max_force_n", math.inf),
        ("max_omega_rad_s", "100"),
        ("max_age_s", 0.0),
        ("max_future_s", None),
        ("max_energy_j", True),
    ],
)
def test_limits_validated(name, value):
    with pytest.raises(ValueError, match=name):
        MessageLimits(**{name: value})


def test_max_age_none_disables_staleness():
    rx = Receiver("student", MessageLimits(max_age_s=None))
    assert rx.accept(encode(student(t=0.0)), now=1e6) is not None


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
        "mean_delay_ms",
        "p99_delay_ms",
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


# --- properties ------------------------------------------------------------------------------

PROPS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def accept_counts_exactly_one(rx: Receiver, payload: bytes, now: float = NOW):
    before = counters(rx)
    out = rx.accept(payload, now)
    after = counters(rx)
    steps = [b - a for a, b in zip((before[0], *before[1]), (after[0], *after[1]), strict=True)]
    assert sorted(steps) == [0] * (len(steps) - 1) + [1]
    assert (out is not None) == (after[0] == before[0] + 1)
    return out


def assert_valid(msg, limits: MessageLimits = LIMITS) -> None:
    """A message that got through satisfies every limit."""
    for name in ("x", "xd", "x_ref", "f_ext", "f_ref", "f_h"):
        value = getattr(msg, name, None)
        if value is not None:
            assert value.shape == (3,) and np.isfinite(value).all()
    assert np.abs(msg.x).max() <= limits.max_position_m
    assert 0 <= msg.e_in <= limits.max_energy_j and 0 <= msg.e_out <= limits.max_energy_j
    if isinstance(msg, StudentState):
        assert 0.0 <= msg.eta <= 1.0 and 0.0 <= msg.omega <= limits.max_omega_rad_s


@PROPS
@given(st.binary(max_size=300))
def test_random_bytes_never_escape(payload):
    for expect in ("teacher", "student"):
        with pytest.raises(MessageError) as info:
            decode(payload, expect, LIMITS)
        assert info.value.kind in CONTENT_REJECTIONS
        rx = Receiver(expect, LIMITS)
        assert accept_counts_exactly_one(rx, payload) is None


@PROPS
@given(st.data())
def test_corrupted_valid_payloads_never_escape(data):
    msg = data.draw(st.sampled_from([student(), teacher()]))
    payload = bytearray(encode(msg))
    cut = data.draw(st.integers(0, len(payload)))
    if data.draw(st.booleans()):
        payload = payload[:cut]
    elif cut < len(payload):
        payload[cut] = data.draw(st.integers(0, 255))
    rx = Receiver("teacher" if isinstance(msg, TeacherState) else "student", LIMITS)
    out = accept_counts_exactly_one(rx, bytes(payload))
    if out is not None:
        assert_valid(out)


ints = st.integers(-(2**63), 2**64 - 1)
leaves = (
    st.none() | st.booleans() | ints | st.floats() | st.text(max_size=10) | st.binary(max_size=10)
)
values = st.recursive(
    leaves,
    lambda children: (
        st.lists(children, max_size=5)
        | st.dictionaries(st.text(max_size=5) | ints, children, max_size=5)
    ),
    max_leaves=20,
)
keys = st.sampled_from(
    [
        "v",
        "k",
        "seq",
        "t",
        "x",
        "xd",
        "f_h",
        "f_ext",
        "eta",
        "x_ref",
        "f_ref",
        "omega",
        "e_in",
        "e_out",
        "e_in_f",
    ]
) | st.text(max_size=5)


@PROPS
@given(st.dictionaries(keys, values, max_size=14))
def test_random_maps_never_escape(mapping):
    payload = msgpack.packb(mapping)
    for expect in ("teacher", "student"):
        try:
            decode(payload, expect, LIMITS)
        except MessageError as err:
            assert err.kind in CONTENT_REJECTIONS
        accept_counts_exactly_one(Receiver(expect, LIMITS), payload)


@PROPS
@given(st.sampled_from([student(), teacher()]), st.data())
def test_perturbed_valid_messages_never_escape(msg, data):
    mapping = raw_map(msg)
    name = data.draw(st.sampled_from(sorted(mapping)))
    action = data.draw(st.sampled_from(["replace", "delete", "element"]))
    if action == "delete":
        del mapping[name]
    elif action == "element" and isinstance(mapping[name], list):
        mapping[name][data.draw(st.integers(0, 2))] = data.draw(values)
    else:
        mapping[name] = data.draw(values)
    payload = msgpack.packb(mapping)
    expect = mapping.get("k") if mapping.get("k") in ("teacher", "student") else "student"
    try:
        assert_valid(decode(payload, expect, LIMITS))
    except MessageError as err:
        assert err.kind in CONTENT_REJECTIONS
    out = accept_counts_exactly_one(Receiver(expect, LIMITS), payload)
    if out is not None:
        assert_valid(out)


def vec(bound: float):
    return st.lists(st.floats(-bound, bound), min_size=3, max_size=3).map(np.array)


def nonneg(bound: float):
    return st.floats(0.0, bound)


seqs = st.integers(0, 2**63 - 1)
times = st.floats(-1e6, 1e6)
teachers = st.builds(
    TeacherState,
    seq=seqs,
    t=times,
    x=vec(3.0),
    xd=vec(10.0),
    f_h=vec(1000.0),
    e_in=nonneg(1e9),
    e_out=nonneg(1e9),
    e_in_f=nonneg(1e9),
)
students = st.builds(
    StudentState,
    seq=seqs,
    t=times,
    x=vec(3.0),
    xd=vec(10.0),
    f_ext=vec(1000.0),
    eta=nonneg(1.0),
    x_ref=vec(3.0),
    f_ref=vec(1000.0),
    omega=nonneg(100.0),
    e_in=nonneg(1e9),
    e_out=nonneg(1e9),
)


@PROPS
@given(teachers | students, st.floats(-1.0, 1.0))
def test_valid_messages_always_accepted(msg, age_s):
    expect = "teacher" if isinstance(msg, TeacherState) else "student"
    rx = Receiver(expect, LIMITS)
    out = rx.accept(encode(msg), now=msg.t + age_s * 0.999)
    assert out == msg
    assert rx.accepted == 1 and rx.received == 1
