"""Recording the link into MCAP and replaying it into a student: the file format in process
(written, read back, cut short, refused), a replay of an in-process run, and a recorder process
beside two real stations over Zenoh, then replayed."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import msgpack
import numpy as np
import pytest
from mcap.writer import Writer
from typer.testing import CliRunner

from common.linkauth import Sealer, direction_key
from common.lockstep import run_lockstep
from common.loop import LoopStats
from common.messages import SCHEMA_VERSION, TeacherState, encode
from common.netutil import free_tcp_port, loopback_endpoint
from common.scenario import load_scenario
from common.transport import InprocBus
from student_station.config import StudentConfig
from student_station.station import StudentStation
from teacher_station.config import TeacherConfig
from teacher_station.station import TeacherStation
from teleteach.cli import app
from teleteach.demo import station_command
from teleteach.recording import RecordingError, RecordingWriter, read_recording
from teleteach.replay import LEAD_S, replay
from tests.fault_procs import Station as Command
from tests.test_zenoh_stations import session_name

TINY = """name = "tiny"
center = [0.45, 0.0]
[[skill]]
name = "S1"
omega = 2.4
demo = {demo}
hands_off = {hands_off}
x  = {{ mean = 0.0,   cos = [0.08], sin = [0.0] }}
y  = {{ mean = 0.0,   cos = [0.0],  sin = [-0.08] }}
fz = {{ mean = -12.0, cos = [6.0],  sin = [0.0] }}
"""


def tiny_scenario(tmp_path: Path, demo_s: float, hands_off_s: float = 1.0) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(demo=demo_s, hands_off=hands_off_s))
    return path


def teacher_sealer(session: str = "s1") -> Sealer:
    """Seals frames as a teacher of ``session`` without a session key does."""
    return Sealer(direction_key(None, session, "teacher"))


def teacher_frame(seq: int, t: float, sealer: Sealer) -> bytes:
    x = np.array([0.45 + 0.01 * np.sin(t), 0.0, 0.2])
    return sealer.seal(encode(TeacherState(seq, t, x, np.zeros(3), np.array([0.0, 0.0, -5.0]))))


def write_synthetic(path: Path, n: int, chunk_bytes: int = 256 * 1024, close: bool = True):
    """``n`` teacher and ``n`` student frames at 1 kHz, received 2 ms after sending; the
    student's frames are foreign bytes (not msgpack). Returns the writer and the frames."""
    writer = RecordingWriter(path, "s1", {"connect": "tcp/127.0.0.1:1"}, chunk_bytes)
    t0 = 1.7e9
    sent = []
    sealer = teacher_sealer()
    for i in range(n):
        t = t0 + i * 1e-3
        frame = teacher_frame(i, t, sealer)
        writer.add("teacher", int(round((t + 2e-3) * 1e9)), frame)
        writer.add("student", int(round((t + 2e-3) * 1e9)), b"\xc1garbage")
        sent.append((t, frame))
    if close:
        writer.close()
    return writer, sent


def test_a_recording_reads_back_with_its_stamps_and_bytes(tmp_path):
    path = tmp_path / "rec.mcap"
    writer, sent = write_synthetic(path, 3000)
    rec = read_recording(path)
    assert rec.complete and rec.session == "s1" and rec.metadata["connect"] == "tcp/127.0.0.1:1"
    teacher = rec.messages["teacher"]
    assert [m.data for m in teacher] == [frame for _, frame in sent]  # the exact bytes
    assert [m.sequence for m in teacher] == list(range(3000))
    # publish_time is the sender's t, log_time the receive time, 2 ms later
    lags = [(m.log_time_ns - m.publish_time_ns) * 1e-6 for m in teacher]
    assert min(lags) == pytest.approx(2.0, abs=1e-3) and max(lags) == pytest.approx(2.0, abs=1e-3)
    assert teacher[0].publish_time_ns == pytest.approx(sent[0][0] * 1e9, abs=500)
    # a frame without a sender time is stamped with its receive time, sequence 0
    student = rec.messages["student"]
    assert len(student) == 3000
    assert all(m.publish_time_ns == m.log_time_ns and m.sequence == 0 for m in student)
    # zstd chunks: well under the raw bytes
    raw = sum(len(f) for _, f in sent)
    assert path.stat().st_size < 0.5 * raw


def test_a_cut_recording_reads_up_to_its_last_whole_chunk(tmp_path):
    path = tmp_path / "cut.mcap"
    writer, sent = write_synthetic(path, 6000, chunk_bytes=32 * 1024, close=False)
    writer.flush()
    whole = path.read_bytes()
    cut = tmp_path / "cut2.mcap"
    cut.write_bytes(whole[: len(whole) - 3000])  # ends inside a chunk
    rec = read_recording(cut)
    assert not rec.complete
    got = [m.data for m in rec.messages["teacher"]]
    assert 0 < len(got) < 6000
    assert got == [frame for _, frame in sent[: len(got)]]  # a prefix, intact
    assert len(got) >= 6000 - 2 * 32 * 1024 // 150  # at most about two chunks lost


def test_a_killed_recorder_leaves_a_readable_file(tmp_path):
    # a writer process killed (SIGKILL) while it writes: no summary, complete chunks readable
    path = tmp_path / "killed.mcap"
    code = (
        "import msgpack\n"
        "from common.linkauth import Sealer, direction_key\n"
        "from teleteach.recording import RecordingWriter\n"
        f"w = RecordingWriter({str(path)!r}, 's1', chunk_bytes=16 * 1024)\n"
        "sealer = Sealer(direction_key(None, 's1', 'teacher'))\n"
        "i = 0\n"
        "while True:\n"
        "    data = {'seq': i, 't': 1.7e9 + i * 1e-3, 'x': [0.45, 0.0, 0.2]}\n"
        "    frame = sealer.seal(msgpack.packb(data))\n"
        "    w.add('teacher', 1_700_000_000_000_000_000 + i * 1_000_000, frame)\n"
        "    i += 1\n"
        "    if i % 500 == 0:\n"
        "        w.flush()\n"
        "        print(i, flush=True)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:  # until some chunks are on disk
            if int(line) >= 3000:
                break
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    rec = read_recording(path)
    seqs = [m.sequence for m in rec.messages["teacher"]]
    assert not rec.complete and len(seqs) >= 1000
    assert seqs == list(range(len(seqs)))


def test_bad_and_foreign_files_are_refused_naming_the_file(tmp_path):
    missing = tmp_path / "missing.mcap"
    with pytest.raises(RecordingError, match="missing.mcap"):
        read_recording(missing)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file at all" * 10)
    with pytest.raises(RecordingError, match=r"junk.mcap: not an MCAP file"):
        read_recording(junk)
    foreign = tmp_path / "foreign.mcap"
    with foreign.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="x")
        ch = w.register_channel("/tf", "cdr", 0)
        w.add_message(ch, 1, b"\x00", 1)
        w.finish()
    with pytest.raises(RecordingError, match=r"foreign.mcap: not a teleteach recording"):
        read_recording(foreign)
    result = CliRunner().invoke(app, ["replay", str(foreign), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "foreign.mcap" in result.output
    empty = tmp_path / "empty.mcap"  # a teleteach file in which the teacher never spoke
    RecordingWriter(empty, "s1").close()
    result = CliRunner().invoke(app, ["replay", str(empty), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "empty.mcap" in result.output and "no teacher" in result.output


def test_a_rolling_recording_is_refused(tmp_path):
    path = tmp_path / "rolling.mcap"
    w = RecordingWriter(path, "s1")
    w.add("teacher", 1, teacher_sealer().seal(b"\x82\xa1k\xafrolling_teacher\xa1v\x02"))
    w.close()
    with pytest.raises(RecordingError, match="periodic scenarios only"):
        replay(path, tmp_path / "o", load_scenario(tiny_scenario(tmp_path, 2.0)), StudentConfig())


def test_a_recording_of_another_schema_version_is_refused(tmp_path):
    path = tmp_path / "v2.mcap"
    old = msgpack.packb({"v": SCHEMA_VERSION - 1, "k": "teacher", "seq": 0})
    w = RecordingWriter(path, "s1")
    w.add("teacher", 1, teacher_sealer().seal(old))
    w.close()
    with pytest.raises(RecordingError, match=rf"v2.mcap: messages of schema v{SCHEMA_VERSION - 1}"):
        replay(path, tmp_path / "o", load_scenario(tiny_scenario(tmp_path, 2.0)), StudentConfig())


class Tap:
    """The student's end of an in-process bus, writing each frame it receives to a recording
    with the student's clock as the receive time."""

    def __init__(self, end, writer: RecordingWriter, clock):
        self.end, self.writer, self.clock = end, writer, clock
        self.session_name, self.session_key = end.session_name, end.session_key

    def publish(self, payload: bytes) -> None:
        self.writer.add("student", int(round(self.clock() * 1e9)), payload)
        self.end.publish(payload)

    def drain(self) -> list[bytes]:
        frames = self.end.drain()
        for frame in frames:
            self.writer.add("teacher", int(round(self.clock() * 1e9)), frame)
        return frames

    def peer_token_alive(self):
        return None

    def close(self) -> None:
        pass


def test_replay_of_an_inproc_run_learns_the_same_frequency(tmp_path):
    scn = load_scenario(tiny_scenario(tmp_path, 14.0))
    path = tmp_path / "inproc.mcap"
    writer = RecordingWriter(path, "inproc")
    bus = InprocBus()
    teacher = TeacherStation(TeacherConfig(), scn, bus.end("teacher"))
    tap = Tap(bus.end("student"), writer, lambda: 0.0)
    student = StudentStation(StudentConfig(), tap)
    tap.clock = student.clock
    # the student waits for the teacher as a live one does (and as the replay starts it)
    lead = int(LEAD_S * 1000)
    run_lockstep([student], bus.flush, lead, [LoopStats(1e3)])
    teacher.clock_origin = student.clock()  # one clock for both
    n = int(scn.duration_s * 1000)
    run_lockstep([teacher, student], bus.flush, n, [LoopStats(1e3), LoopStats(1e3)])
    writer.close()
    from teleteach.results import skills_from_trace

    live = skills_from_trace(scn, student.trace.arrays(), teacher.scenario_t0_clock)
    results = replay(path, tmp_path / "replay", scn, StudentConfig())
    assert results["network"]["received"] == results["recording"]["messages"]["teacher"] > 0.9 * n
    assert results["recording"]["scenario_t0_unix_s"] == pytest.approx(
        teacher.scenario_t0_clock, abs=2e-3
    )
    omega_live, omega_replay = live[0]["omega_learned"], results["skills"][0]["omega_learned"]
    print(f"Ω in process {omega_live:.4f}, replay {omega_replay:.4f} rad/s")
    # it learnt from 2.0 and took over (Ω 0.1% off, the replay 0.004% from the live run's)
    assert omega_replay == pytest.approx(scn.skills[0].omega, rel=0.002)
    assert omega_replay == pytest.approx(omega_live, rel=0.002)
    assert json.loads((tmp_path / "replay" / "results.json").read_text())["transport"] == "replay"


def demo_omega(trace: dict, t0: float, t_from: float, t_to: float) -> float:
    """The student's mean learned Ω between scenario times ``t_from`` and ``t_to`` (s)."""
    t = np.asarray(trace["t_clock"]) - t0
    inside = (t >= t_from) & (t < t_to)
    return float(np.mean(np.asarray(trace["omega"]).ravel()[inside]))


def rates_hz(messages, t0_ns: int, t1_ns: int) -> float:
    inside = [m for m in messages if t0_ns <= m.log_time_ns <= t1_ns]
    return len(inside) / ((t1_ns - t0_ns) * 1e-9)


def run_recorded(scn_path: Path, duration_s: float, live: Path, rec_path: Path) -> str:
    """A recorder process, then a student and (once the recorder sees the student) a teacher
    over Zenoh on loopback, their outputs in ``live``; the recorder stopped by SIGTERM after
    them. Returns the session name."""
    endpoint, session = loopback_endpoint(free_tcp_port()), session_name()
    procs: list[Command] = []
    try:
        recorder = Command(
            [sys.executable, "-m", "teleteach", "record", "--session", session,
             "--connect", endpoint, "--out", str(rec_path)]
        )  # fmt: skip
        procs.append(recorder)
        extra = ["--skills", str(live / "skills"), "--wait-peer", "120"]
        cmds = {
            role: station_command(role, session, endpoint, duration_s, live, scn_path)
            for role in ("student", "teacher")
        }
        procs.append(Command(cmds["student"] + extra))
        recorder.wait_for("record: student present", timeout=60)  # before the teacher starts
        procs.append(Command(cmds["teacher"]))
        for p in reversed(procs[1:]):  # the teacher first: its log, should it fail
            p.finish(timeout=120)
        recorder.p.send_signal(signal.SIGTERM)
        recorder.wait_for("record: wrote", timeout=20)
        recorder.finish(timeout=10)
    finally:
        for p in procs:
            if p.p.poll() is None:
                p.p.kill()
                p.p.wait(timeout=10)
    return session


@pytest.mark.integration
def test_a_recorder_beside_two_stations_then_replay(tmp_path):
    # the learner's Ω wanders over the first cycles and settles after ~4 (S1 reaches autonomy
    # at ~13 s in process), so 14 s of demonstration; the stations run past the hands-off
    scn_path = tiny_scenario(tmp_path, 14.0, 2.0)
    scn = load_scenario(scn_path)
    live, rec_path = tmp_path / "live", tmp_path / "link.mcap"
    session = run_recorded(scn_path, scn.duration_s + 0.5, live, rec_path)
    rec = read_recording(rec_path)
    assert rec.complete and rec.session == session
    teacher = rec.messages["teacher"]
    # the teacher's stream from its first few messages (its link to the recorder comes up as
    # it meets the student), then in order
    seqs = [m.sequence for m in teacher]
    assert seqs[0] <= 50 and seqs == sorted(set(seqs))
    # the whole run, and both directions at the rate each station received the other's on the
    # same machine (a loaded machine loses the same messages for the recorder as for a station)
    t0_ns, t1_ns = teacher[0].log_time_ns, teacher[-1].log_time_ns
    assert (t1_ns - t0_ns) * 1e-9 >= scn.duration_s - 0.1
    reports = {r: json.loads((live / f"{r}.json").read_text()) for r in ("teacher", "student")}
    for role, peer in (("teacher", "student"), ("student", "teacher")):
        peer_rate = reports[peer]["network"]["received"] / reports[peer]["loop"]["wall_s"]
        rate = rates_hz(rec.messages[role], t0_ns, t1_ns)
        print(f"{role}: recorded {rate:.0f} Hz, the {peer} received {peer_rate:.0f} Hz")
        assert 0.95 * peer_rate <= rate <= 1010.0
    # received after the sender's stamp (its tick's deadline), a few ms later on loopback (more
    # when a loaded machine runs the sender's tick late). The stamp is the deadline on the
    # monotonic clock carried to wall-clock time by an origin read once, just after the loop
    # starts; the receive time is the recorder's wall clock. The origin's reading (µs late) and
    # the system clock's slew since (ppm) let a frame relayed within microseconds read a few µs
    # early; a stamp more than a millisecond in the future would be a wrong clock
    lags_ms = np.array([(m.log_time_ns - m.publish_time_ns) * 1e-6 for m in teacher])
    assert lags_ms.min() >= -1.0 and np.median(lags_ms) < 50.0
    results = replay(rec_path, tmp_path / "replay", scn, StudentConfig())
    assert results["network"]["received"] == len(teacher)
    # the replayed student learns the frequency (from its initial 2.0 rad/s), as the live student
    # learned it by the end of the demonstration (its last 4 s: whether a student reaches
    # autonomy in time, so that Ω holds through hands-off, depends on the messages the loaded
    # machine lost and, live, on its own missed ticks)
    t0 = results["recording"]["scenario_t0_unix_s"]
    live_trace = dict(np.load(live / "student_trace.npz"))
    replay_trace = dict(np.load(tmp_path / "replay" / "student_trace.npz"))
    omega_live, omega_replay = (demo_omega(tr, t0, 10.0, 14.0) for tr in (live_trace, replay_trace))
    print(f"Ω over the demo's last 4 s: live {omega_live:.4f}, replay {omega_replay:.4f} rad/s")
    assert omega_replay == pytest.approx(scn.skills[0].omega, rel=0.05)  # it learnt from 2.0
    assert omega_replay == pytest.approx(omega_live, rel=0.01)


def test_record_refuses_bad_options(tmp_path):
    out = str(tmp_path / "r.mcap")
    result = CliRunner().invoke(app, ["record", "--out", out])
    assert result.exit_code == 2 and "connect" in result.output
    bad = ["record", "--out", out, "--connect", "tcp/127.0.0.1:1", "--session", "a/b"]
    result = CliRunner().invoke(app, bad)
    assert result.exit_code == 2 and "record.session" in result.output and "a/b" in result.output
    result = CliRunner().invoke(app, [*bad[:4], "not-an-endpoint"])
    assert result.exit_code == 2 and "not-an-endpoint" in result.output
