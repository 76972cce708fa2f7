"""The rolling stations' messages: round trips bit for bit, out-of-range, foreign and corrupted
payloads rejected by kind and counted, never decoded into a message."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.errors import MessageError
from common.messages import SCHEMA_VERSION, MessageLimits, TeacherState, decode, encode
from common.receiver import Receiver
from common.rolling_messages import RollingStudentState, RollingTeacherState

LIMITS = MessageLimits()
NOW = 50.0


def teacher(**changes) -> RollingTeacherState:
    values = dict(
        seq=3, t=NOW - 0.01, x=np.array([0.5, -0.06, 0.28]), xd=np.array([0.0, 0.1, 0.0]),
        f_h=np.array([0.0, 0.0, -5.0]), mode=3.0, gamma=1.0, u=np.array([0.0, 0.0, 1.5]),
        phase=5.0, scn=3716357600.0, done=0.0,
    )  # fmt: skip
    return RollingTeacherState(**{**values, **changes})


def student(**changes) -> RollingStudentState:
    values = dict(
        seq=9, t=NOW - 0.01, x=np.array([0.5, 0.02, 0.24]), xd=np.array([0.0, 0.09, 0.0]),
        f_kf=np.array([0.1, 0.8, -2.0]), phase=5.0, stage=3.0, stroke=2.0, sphase=0.4,
        beta=1.0, delta_n=1.2, h_n=2.5, dough=np.array([0.004, 0.015, 0.25]),
    )  # fmt: skip
    return RollingStudentState(**{**values, **changes})


@pytest.mark.parametrize("msg", [teacher(), student()], ids=["teacher", "student"])
def test_rolling_messages_round_trip_bit_for_bit(msg):
    kind = "rolling_teacher" if isinstance(msg, RollingTeacherState) else "rolling_student"
    back = decode(encode(msg), kind, LIMITS)
    assert back == msg and type(back) is type(msg)


@pytest.mark.parametrize(
    ("msg", "field"),
    [
        (teacher(gamma=2.0), "gamma"),
        (teacher(mode=7.0), "mode"),
        (teacher(phase=1e6), "phase"),
        (teacher(u=np.array([0.0, 0.0, 5e3])), "u"),
        (student(stage=9.0), "stage"),
        (student(sphase=-0.5), "sphase"),
        (student(f_kf=np.array([0.0, 0.0, -2e3])), "f_kf"),
        (student(beta=float("nan")), "beta"),
    ],
)
def test_out_of_range_and_non_finite_fields_are_rejected_naming_the_field(msg, field):
    kind = "rolling_teacher" if isinstance(msg, RollingTeacherState) else "rolling_student"
    with pytest.raises(MessageError) as info:
        decode(encode(msg), kind, LIMITS)
    assert info.value.kind in ("out_of_range", "non_finite") and field in str(info.value)


def test_a_periodic_station_and_a_rolling_one_reject_each_others_messages():
    p1 = TeacherState(1, NOW, np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(MessageError, match="schema"):
        decode(encode(p1), "rolling_teacher", LIMITS)
    with pytest.raises(MessageError, match="schema"):
        decode(encode(student()), "student", LIMITS)
    with pytest.raises(MessageError):
        decode(encode(teacher()), "rolling_student", LIMITS)
    assert isinstance(decode(encode(p1), "teacher", LIMITS), TeacherState)


def test_the_receiver_counts_replays_and_bad_payloads_and_keeps_the_good():
    rx = Receiver("rolling_teacher", LIMITS)
    good = encode(teacher(seq=4))
    assert rx.accept(good, NOW) is not None
    assert rx.accept(good, NOW) is None  # a replay
    assert rx.accept(encode(teacher(seq=5, gamma=3.0)), NOW) is None
    assert rx.accept(b"\x81\xa1v\x02", NOW) is None
    assert rx.accept(encode(teacher(seq=6, t=NOW - 10.0)), NOW) is None  # stale
    assert rx.accept(encode(teacher(seq=7)), NOW) is not None
    c = rx.counts
    assert (c["duplicate"], c["out_of_range"], c["stale"], rx.accepted) == (1, 1, 1, 2)
    assert c["schema"] + c["malformed"] + c["version"] == 1


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 279), st.integers(0, 255))
def test_any_single_byte_corruption_is_a_message_error_or_a_valid_message(pos, value):
    payload = bytearray(encode(student()))
    payload[pos % len(payload)] = value
    try:
        msg = decode(bytes(payload), "rolling_student", LIMITS)
    except MessageError:
        return
    assert isinstance(msg, RollingStudentState)
    assert 0.0 <= msg.stage <= 6.0 and 0.0 <= msg.beta <= 1.0 and np.all(np.isfinite(msg.f_kf))


def test_a_map_from_another_encoder_takes_the_general_path():
    m = student()
    d = {"v": SCHEMA_VERSION, "k": "rolling_student"}
    for name, value in m._asdict().items():
        d[name] = value.tolist() if isinstance(value, np.ndarray) else value
    back = decode(msgpack.packb(d), "rolling_student", LIMITS)
    assert back == m
