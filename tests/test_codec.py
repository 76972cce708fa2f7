"""The fixed msgpack layout of the stations' messages (common.codec): any msgpack reader reads
it as the schema's map, and the compiled fast path agrees with the general path on every
payload, foreign or malformed ones included."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.codec import FixedLayout, unpack
from common.errors import MessageError
from common.messages import (
    _FIXED,
    MessageLimits,
    StudentState,
    TeacherState,
    decode,
    encode,
)

LIMITS = MessageLimits(max_age_s=None)
X = np.array([0.45, -0.01, 0.2])


def student(seq=7, **kw) -> StudentState:
    base = dict(
        seq=seq,
        t=1234.5,
        x=X,
        xd=-X,
        f_ext=np.array([0.1, 0.2, -12.0]),
        eta=0.25,
        x_ref=X + 0.001,
        f_ref=np.array([0.0, 0.0, -11.0]),
        omega=2.4,
        e_in=3.0,
        e_out=1.0,
    )
    base.update(kw)
    return StudentState(**base)


def teacher(seq=7, **kw) -> TeacherState:
    base = dict(
        seq=seq,
        t=99.0,
        x=X,
        xd=X,
        f_h=np.array([1.0, 2.0, -3.0]),
        e_in=0.5,
        e_out=0.25,
        e_in_f=0.125,
    )
    base.update(kw)
    return TeacherState(**base)


@pytest.mark.parametrize("msg", [student(), teacher(), student(seq=2**63 - 1), teacher(seq=0)])
def test_the_payload_is_the_schema_map_for_any_msgpack_reader(msg):
    kind = "student" if isinstance(msg, StudentState) else "teacher"
    data = msgpack.unpackb(encode(msg))
    assert data["v"] == 2 and data["k"] == kind and data["seq"] == msg.seq
    for name in msg._fields:
        value = getattr(msg, name)
        assert np.array_equal(data[name], value), name
    assert decode(encode(msg), kind, LIMITS) == msg


def test_a_foreign_encoding_of_the_same_message_decodes_the_same():
    msg = student(seq=2**40)  # msgpack itself writes it as a uint64 too
    d = msgpack.unpackb(encode(msg))
    reordered = msgpack.packb(dict(reversed(list(d.items()))))  # keys in another order
    small_ints = msgpack.packb({**d, "seq": 7, "eta": 0})  # ints where floats were
    assert len(reordered) == len(encode(msg))  # same length, other bytes: not the layout
    assert decode(reordered, "student", LIMITS) == msg
    assert decode(small_ints, "student", LIMITS) == student(seq=7, eta=0.0)


def test_a_value_out_of_range_in_the_fixed_layout_names_the_field():
    payload = encode(student(eta=1.5))
    with pytest.raises(MessageError) as err:
        decode(payload, "student", LIMITS)
    assert err.value.kind == "out_of_range" and "eta" in str(err.value)
    payload = encode(student(x_ref=np.array([0.0, np.nan, 0.0])))
    with pytest.raises(MessageError) as err:
        decode(payload, "student", LIMITS)
    assert err.value.kind == "non_finite" and "x_ref[1]" in str(err.value)


@given(st.integers(0, 257), st.integers(0, 255))
def test_any_single_byte_changed_is_decoded_as_the_general_path_decodes_it(i, byte):
    payload = bytearray(encode(student()))
    i %= len(payload)
    payload[i] = byte
    payload = bytes(payload)
    try:
        general = decode(bytearray(payload), "student", LIMITS)  # bytearray: never the fast path
    except MessageError as e:
        with pytest.raises(MessageError) as fast:
            decode(payload, "student", LIMITS)
        assert fast.value.kind == e.kind
    else:
        assert decode(payload, "student", LIMITS) == general


def test_the_fast_path_reads_only_its_own_layout():
    fixed = _FIXED["teacher"]
    lo, hi = LIMITS._slot_bounds["teacher"]
    values = np.empty(len(fixed.slots) - 1)
    other = encode(student())
    buf = np.frombuffer(other, dtype=np.uint8)
    assert unpack(buf, fixed.template, fixed.mask, fixed.offsets, values, lo, hi) == -1
    own = np.frombuffer(encode(teacher(seq=5)), dtype=np.uint8)
    assert unpack(own, fixed.template, fixed.mask, fixed.offsets, values, lo, hi) == 5
    assert values[0] == 99.0 and values[-1] == 0.125


def test_a_layout_too_big_for_a_fixmap_is_refused():
    with pytest.raises(ValueError, match="fixmap"):
        FixedLayout("x", 2, {f"f{i}": "scalar" for i in range(14)})
