"""Bad input never escapes: random bytes, corrupted payloads, random maps and perturbed valid
messages are rejected and counted, never raised; valid messages are always accepted."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common.errors import MessageError
from common.messages import (
    CONTENT_REJECTIONS,
    MessageLimits,
    StudentState,
    TeacherState,
    decode,
    encode,
)
from common.receiver import Receiver
from tests.test_messages import LIMITS, NOW, counters, raw_map, student, teacher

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
