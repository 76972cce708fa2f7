"""The authenticated frame (:mod:`common.linkauth`) and its place in :class:`PeerLink`: forged,
reflected, replayed, foreign and truncated frames are counted and never reach the decoder; a
restarted peer is recognised by its new epoch."""

from __future__ import annotations

import secrets

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.errors import MessageError
from common.linkauth import (
    OVERHEAD,
    RETIRED_MAX,
    LinkAuth,
    Opener,
    Sealer,
    direction_key,
    payload_of,
)
from common.liveliness import LinkConfig
from common.messages import MessageLimits, TeacherState, encode
from common.station_base import PeerLink
from common.transport import InprocBus

MASTER = secrets.token_bytes(32)
PAYLOAD = b"\x85\xa1v\x02 a msgpack map"


def teacher_key(master: bytes | None = MASTER, session: str = "s1") -> bytes:
    return direction_key(master, session, "teacher")


def rejected(opener: Opener, frame: bytes) -> str:
    with pytest.raises(MessageError) as err:
        opener.open(frame)
    return err.value.kind


def test_a_fresh_frame_opens_to_its_payload():
    sealer, opener = Sealer(teacher_key()), Opener(teacher_key())
    frame = sealer.seal(PAYLOAD)
    assert len(frame) == len(PAYLOAD) + OVERHEAD
    assert opener.open(frame) == PAYLOAD
    assert opener.open(sealer.seal(b"")) == b""
    assert payload_of(frame) == PAYLOAD


def test_every_flipped_byte_fails_the_tag():
    sealer, opener = Sealer(teacher_key()), Opener(teacher_key())
    frame = sealer.seal(PAYLOAD)
    for i in range(len(frame)):
        forged = bytearray(frame)
        forged[i] ^= 0x01
        assert rejected(opener, bytes(forged)) == "auth_failed", i
    assert opener.open(frame) == PAYLOAD  # the forgeries left the state alone


def test_reflection_and_other_session_and_other_key_fail():
    opener = Opener(teacher_key())
    reflected = Sealer(direction_key(MASTER, "s1", "student")).seal(PAYLOAD)
    assert rejected(opener, reflected) == "auth_failed"
    assert rejected(opener, Sealer(teacher_key(session="s2")).seal(PAYLOAD)) == "auth_failed"
    assert rejected(opener, Sealer(teacher_key(secrets.token_bytes(32))).seal(PAYLOAD)) == (
        "auth_failed"
    )
    assert rejected(opener, Sealer(teacher_key(None)).seal(PAYLOAD)) == "auth_failed"


def test_without_a_key_the_sessions_are_still_apart():
    opener = Opener(teacher_key(None, "s1"))
    assert opener.open(Sealer(teacher_key(None, "s1")).seal(PAYLOAD)) == PAYLOAD
    assert rejected(opener, Sealer(teacher_key(None, "s2")).seal(PAYLOAD)) == "auth_failed"


def test_replayed_and_reordered_frames_are_refused():
    sealer, opener = Sealer(teacher_key()), Opener(teacher_key())
    frames = [sealer.seal(b"%d" % i) for i in range(4)]
    assert opener.open(frames[0]) == b"0"
    assert opener.open(frames[2]) == b"2"  # a gap is not a replay
    assert rejected(opener, frames[2]) == "replayed"
    assert rejected(opener, frames[1]) == "replayed"  # late, below the high-water mark
    assert rejected(opener, frames[0]) == "replayed"
    assert opener.open(frames[3]) == b"3"


def test_a_restarted_peer_is_a_new_epoch_and_the_old_one_is_retired():
    key = teacher_key()
    first, opener = Sealer(key), Opener(key)
    old = [first.seal(b"old %d" % i) for i in range(100)]
    for frame in old[:50]:
        opener.open(frame)
    restarted = Sealer(key)  # counts from 0 again
    assert restarted.epoch != first.epoch
    assert opener.open(restarted.seal(b"new 0")) == b"new 0"
    assert opener.epoch == restarted.epoch
    # the old run's frames, even those never seen, are refused: its epoch ended
    assert rejected(opener, old[60]) == "replayed"
    assert rejected(opener, old[10]) == "replayed"
    assert opener.open(restarted.seal(b"new 1")) == b"new 1"


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=80))
def test_garbage_never_opens_and_raises_only_message_error(data):
    assert rejected(Opener(teacher_key()), data) == "auth_failed"


def test_truncated_frames_fail():
    sealer, opener = Sealer(teacher_key()), Opener(teacher_key())
    frame = sealer.seal(PAYLOAD)
    for n in (0, 1, OVERHEAD - 1, OVERHEAD, len(frame) - 1):
        assert rejected(opener, frame[:n]) == "auth_failed"


# --- in PeerLink ---------------------------------------------------------------------------------

LIMITS = MessageLimits()


def student_link(bus: InprocBus, clock, key: bytes | None = None) -> PeerLink:
    end = bus.end("student")
    end.session_key = key
    return PeerLink("student", end, LinkConfig(), LIMITS, clock)


def teacher_state(seq: int, t: float) -> bytes:
    return encode(TeacherState(seq, t, np.array([0.5, 0.0, 0.3]), np.zeros(3), np.zeros(3)))


def test_peer_link_counts_bad_frames_and_never_raises():
    bus, now = InprocBus("s1"), [0.0]
    link = student_link(bus, lambda: now[0])
    teacher = LinkAuth("teacher", "student", "s1", None).sealer
    good = [teacher.seal(teacher_state(i, 0.0)) for i in range(3)]
    forged = bytearray(good[2])
    forged[20] ^= 0xFF
    box = bus._boxes["student"]
    box.extend([good[0], good[1], good[1], good[0], bytes(forged), b"", b"\x00" * 40])
    box.append(teacher_state(9, 0.0))  # a bare payload, no frame
    box.append(LinkAuth("teacher", "student", "other", None).sealer.seal(teacher_state(9, 0.0)))
    link.poll()
    stats = link.stats()
    assert (stats["accepted"], stats["replayed"], stats["auth_failed"]) == (2, 2, 5)
    assert stats["received"] == 2  # nothing but the two good frames reached the decoder
    assert link.last.seq == 1


def test_peer_link_accepts_a_restarted_teacher_by_its_epoch_and_not_its_old_frames():
    bus, now = InprocBus("s1"), [0.0]
    link = student_link(bus, lambda: now[0], MASTER)
    box = bus._boxes["student"]
    first = LinkAuth("teacher", "student", "s1", MASTER).sealer
    old = [first.seal(teacher_state(i, 0.0)) for i in range(600)]
    box.extend(old[:500])
    link.poll()
    assert link.last.seq == 499
    again = LinkAuth("teacher", "student", "s1", MASTER).sealer  # seq and counter from 0
    now[0] = 0.5
    box.extend([again.seal(teacher_state(0, 0.5)), old[550], old[100]])
    link.poll()
    assert link.last.seq == 0 and link.last.t == 0.5
    assert link.stats()["replayed"] == 2 and link.receiver.reordered == 0


def test_a_replay_after_the_peer_was_lost_is_still_refused():
    bus, now = InprocBus("s1"), [0.0]
    link = student_link(bus, lambda: now[0])
    teacher = LinkAuth("teacher", "student", "s1", None).sealer
    frames = [teacher.seal(teacher_state(i, 0.0)) for i in range(50)]
    bus._boxes["student"].extend(frames)
    assert link.poll() == "present"
    now[0] = 0.3  # silent for longer than the peer timeout, younger than max_age_s
    assert link.poll() == "lost"
    bus._boxes["student"].extend(frames[-10:])
    link.poll()
    assert not link.present and link.stats()["replayed"] == 10 and link.receiver.accepted == 50


def test_the_retired_epochs_are_bounded_and_the_newest_are_kept():
    key = teacher_key()
    opener = Opener(key)
    runs = [Sealer(key, epoch=e) for e in range(RETIRED_MAX + 10)]
    firsts = [s.seal(b"x") for s in runs]
    for frame in firsts:
        opener.open(frame)
    assert len(opener.retired) == RETIRED_MAX
    assert rejected(opener, runs[-2].seal(b"y")) == "replayed"  # a recent run: still ended
    assert opener.open(runs[0].seal(b"z")) == b"z"  # forgotten: taken as a new epoch
