"""``teleteach replay``: a recorded teacher stream fed into an in-process student.

The student runs on simulated time whose clock is the recording's: its tick ``k`` at
``origin + k dt`` receives every teacher frame the recorder had received by then, so the
student sees the stream as the live student did (same stamps, same staleness, same gaps).
Its own messages go nowhere. Periodic scenarios only: a rolling recording is refused.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import msgpack

from common.lockstep import run_lockstep
from common.loop import LoopStats
from common.messages import SCHEMA_VERSION
from common.scenario import Scenario, scenario_namer
from student_station.config import StudentConfig
from student_station.skill_file import SkillLibrary
from student_station.station import StudentStation
from teleteach.recording import Recorded, Recording, RecordingError, _payload, read_recording
from teleteach.results import netem_entry, skills_from_trace
from teleteach.runtime import write_station_outputs

LEAD_S = 0.5  # the student starts this long before the first teacher frame (settled, waiting)
_NS = 1e-9
_SLACK_NS = 1000  # float64 resolves Unix seconds to ~0.2 µs: a frame due at a tick is not late


class RecordedStream:
    """The recorded teacher frames as a student's transport (:class:`common.transport.Transport`):
    :meth:`drain` returns those received by ``clock()`` (s, Unix time); :meth:`publish` counts."""

    def __init__(
        self,
        frames: list[Recorded],
        clock: Callable[[], float],
        session_name: str = "teleteach",
        session_key: bytes | None = None,
    ) -> None:
        self._frames = frames
        self._next = 0
        self.clock = clock
        self.sent = 0
        # the recorded session's frames are opened as they arrived live (the live session's
        # name and key: a frame from another session or a tampered file is counted, not used)
        self.session_name = session_name
        self.session_key = session_key

    def publish(self, payload: bytes) -> None:
        self.sent += 1

    def drain(self) -> list[bytes]:
        now_ns = self.clock() / _NS + _SLACK_NS
        out: list[bytes] = []
        frames, i = self._frames, self._next
        while i < len(frames) and frames[i].log_time_ns <= now_ns:
            out.append(frames[i].data)
            i += 1
        self._next = i
        return out

    def peer_token_alive(self) -> bool | None:
        return None

    def close(self) -> None:
        pass


def _header(frame: bytes) -> tuple[object, object]:
    """The message kind ``k`` and schema version ``v`` of a frame (None where it holds none)."""
    payload = _payload(frame)
    if len(payload) > 4096:
        return None, None
    try:
        data = msgpack.unpackb(payload, raw=False)
    except Exception:  # not msgpack: the student's receiver will count it malformed
        return None, None
    return (data.get("k"), data.get("v")) if isinstance(data, dict) else (None, None)


def check_periodic(rec: Recording) -> list[Recorded]:
    """The recording's teacher frames; :class:`RecordingError` if there are none or if they
    are a rolling teacher's (replay runs periodic scenarios only)."""
    frames = rec.messages["teacher"]
    if not frames:
        raise RecordingError(f"{rec.path}: no teacher messages to replay")
    kinds, versions = zip(*(_header(m.data) for m in frames[:50]), strict=True)
    if "rolling_teacher" in kinds:
        raise RecordingError(
            f"{rec.path}: a rolling (dough) recording; replay supports periodic scenarios only"
        )
    old = {v for v in versions if type(v) is int and v != SCHEMA_VERSION}
    if old and SCHEMA_VERSION not in versions:
        raise RecordingError(
            f"{rec.path}: messages of schema v{min(old)}, this build reads v{SCHEMA_VERSION}; "
            "replay it with the version that recorded it"
        )
    return frames


def scenario_start_clock(rec: Recording) -> float:
    """When the teacher started its scenario (s, Unix time): it starts on the first student
    message it hears, so the later of its own first frame's ``t`` and the first student frame
    received. Exact to a tick or two when the recorder ran before both stations."""
    first_teacher = rec.messages["teacher"][0].publish_time_ns
    students = [m.log_time_ns for m in rec.messages["student"] if m.log_time_ns >= first_teacher]
    return max(first_teacher, students[0] if students else first_teacher) * _NS


def replay(
    path: Path,
    out: Path,
    scenario: Scenario,
    student_cfg: StudentConfig,
    seed: int = 0,
    on_tick: Callable[[int], None] | None = None,
    session_key: bytes | None = None,
) -> dict:
    """Replay the teacher stream recorded in ``path`` into a student (sensor noise seeded by
    ``seed``; ``session_key`` the live session's ``session.key`` if it ran with ``--tls``);
    writes ``out/results.json``, the student's report, trace and learned skills."""
    rec = read_recording(path)
    frames = check_periodic(rec)
    out.mkdir(parents=True, exist_ok=True)
    cfg = dataclasses.replace(
        student_cfg, sensing=dataclasses.replace(student_cfg.sensing, seed=seed)
    )
    library = SkillLibrary(out / "skills", scenario_namer(scenario))
    stream = RecordedStream(frames, time.time, rec.session, session_key)
    student = StudentStation(cfg, stream, on_autonomous=library.save)
    origin = frames[0].log_time_ns * _NS - LEAD_S
    student.clock_origin = origin
    stream.clock = student.clock
    n = math.ceil((frames[-1].log_time_ns * _NS - origin) / student.dt) + 1
    stats = LoopStats(1.0 / student.dt)
    t0 = time.perf_counter()
    run_lockstep([student], lambda: None, n, [stats], on_tick)
    stats.wall_s = time.perf_counter() - t0
    library.flush()
    loop = stats.summary()
    write_station_outputs(student, loop, out)
    results = replay_results(rec, scenario, seed, student, loop, stats.wall_s)
    results["skill_files"] = [str(p) for p in library.paths]
    (out / "results.json").write_text(json.dumps(results, indent=2))
    return results


def replay_results(
    rec: Recording,
    scenario: Scenario,
    seed: int,
    student: StudentStation,
    loop: dict,
    wall_s: float,
) -> dict:
    """``results.json`` of a replay: the keys of a live run's (:func:`teleteach.results.
    build_results`) for what one student can tell, and ``recording`` (what was replayed)."""
    report = student.report()
    trace = student.trace.arrays()
    t0_clock = scenario_start_clock(rec)
    net = report["network"]
    recorded = len(rec.messages["teacher"])
    tdpa = report["tdpa"]
    return {
        "scenario": scenario.name,
        "transport": "replay",
        "seed": seed,
        "netem": netem_entry(None),
        "tdpa": bool(tdpa["enabled"]),
        "skills": skills_from_trace(scenario, trace, t0_clock),
        "teleop": report["teleop"],
        "passivity": {
            "min_channel_energy_j": None,
            "dissipated_j": tdpa.get("dissipated_j", 0.0),
            "diverged": report["bounds"]["diverged"],
            "tank": report["tank"],
        },
        "safety": {"teacher": None, "student": report["safety"]},
        "network": {
            "sent": recorded,
            "received": net["received"],
            "lost": max(recorded - net["received"], 0),
            **{k: net[k] for k in ("rejected", "duplicates", "reordered", "late")},
            "mean_delay_ms": net["mean_delay_ms"],
            "p99_delay_ms": net["p99_delay_ms"],
        },
        "loop": {
            "rate_hz": loop["rate_hz"],
            "ticks": loop["ticks"],
            "overruns": loop["overruns"],
            "p99_tick_ms": loop["p99_tick_ms"],
            "student": loop,
        },
        "events": {"student": net["events"]},
        "recording": {
            "path": str(rec.path),
            "session": rec.session,
            "complete": rec.complete,
            "messages": {role: len(items) for role, items in rec.messages.items()},
            "first_teacher_seq": rec.messages["teacher"][0].sequence,
            "scenario_t0_unix_s": t0_clock,
        },
        "wall_s": wall_s,
        "sim_s": report["sim_s"],
    }
