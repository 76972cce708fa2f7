"""Wire messages: round trips, every rejection kind, counters. Bad input: ``test_messages_fuzz.py``;
the stream checks and delay statistics of :class:`Receiver`: ``test_receiver.py``."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from common.errors import MessageError
from common.messages import (
    SCHEMA_VERSION,
    MessageLimits,
    StudentState,
    TeacherState,
    decode,
    encode,
)
from common.receiver import REJECTIONS, Receiver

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
