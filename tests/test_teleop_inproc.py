"""Bilateral teleoperation at fixed η, both stations in one process on simulated time."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from common.lockstep import run_lockstep
from common.loop import LoopStats
from common.messages import SCHEMA_VERSION, TeacherState, encode
from common.scenario import parse_scenario
from common.transport import InprocBus
from student_station.autonomy import AutonomyConfig
from student_station.config import StudentConfig
from student_station.reference import Reference
from student_station.station import StudentStation
from teacher_station.config import TeacherConfig
from teacher_station.station import TeacherStation
from teleteach.runtime import run_inproc

# plain bilateral teleoperation: η pinned at 0, no learner (the autonomy tests are elsewhere)
TELEOP = StudentConfig(eta=0.0, learn=False)


def only_s1(paper):
    return parse_scenario(
        {
            "name": "s1",
            "center": list(paper.center),
            "skill": [
                {
                    "name": "S1",
                    "omega": 2.4,
                    "demo": 30.0,
                    "hands_off": 5.0,
                    "x": {"cos": [0.08]},
                    "y": {"sin": [-0.08]},
                    "fz": {"mean": -12.0, "cos": [6.0]},
                }
            ],
        },
        "test",
    )


class Pair:
    """Both stations on one bus, stepped in lockstep."""

    def __init__(self, scenario, student_cfg=None, teacher_cfg=None, reference=None):
        self.bus = InprocBus()
        self.teacher = TeacherStation(
            teacher_cfg or TeacherConfig(), scenario, self.bus.end("teacher")
        )
        self.student = StudentStation(
            student_cfg or TELEOP, self.bus.end("student"), reference=reference
        )
        self.stats = [LoopStats(1000.0), LoopStats(1000.0)]

    def run(self, seconds, on_tick=None):
        run_lockstep(
            [self.teacher, self.student],
            self.bus.flush,
            int(round(seconds * 1000)),
            self.stats,
            on_tick,
        )

    def run_with_student_stalls(self, ticks: int, every: int | None, length: int) -> int:
        """Lockstep until the teacher has run ``ticks`` ticks; every ``every`` of them (None:
        never) the student coasts ``length`` ticks while the teacher runs on. Returns the
        student's ticks coasted through."""
        teacher, student, bus = self.teacher, self.student, self.bus
        missed = 0
        while teacher.k < ticks:
            teacher.tick()
            if every is not None and teacher.k % every == 0:
                student.coast(length)
                missed += length
                for _ in range(length - 1):
                    bus.flush()
                    teacher.tick()
            else:
                student.tick()
            bus.flush()
        return missed


@pytest.fixture(scope="module")
def s1_run(paper):
    return run_inproc(only_s1(paper), TeacherConfig(), TELEOP, 10.0)


def test_student_follows_teacher_by_position_and_force(s1_run):
    tele = s1_run.student.report()["teleop"]
    assert tele["xy_rmse_m"] <= 5e-3
    assert tele["force_rmse_n"] <= 2.0
    net = s1_run.student.report()["network"]
    assert net["rejected"] == 0 and net["accepted"] > 9000
    # the SR really presses on the table with the operator's profile (−6 … −18 N)
    tr = s1_run.student.trace.arrays()
    late = tr["t"] > 3.0
    fz = tr["f_ext"][late, 2]
    assert -14.0 < fz.mean() < -10.0 and fz.min() < -15.0 and fz.max() > -9.0
    # and draws the circle the operator's hand leads: about 8 cm round the centre (the hand is a
    # 600 N/m spring dragging the teacher robot's inertia, so the path runs a little wide)
    r = np.linalg.norm(tr["x"][late, :2] - np.array([0.45, 0.0]), axis=1)
    assert abs(r.mean() - 0.08) < 0.01 and np.ptp(r) < 0.02


def test_teacher_renders_the_students_contact_force(s1_run):
    tr = s1_run.teacher.trace.arrays()
    late = tr["t"] > 3.0
    # at η = 0 the rendered force is the contact reaction −f_ext,s
    assert np.allclose(tr["f_render"][late], -tr["f_ext_s"][late], atol=1e-9)
    assert tr["f_render"][late, 2].mean() > 9.0  # the table pushes back on the hand


def test_inproc_runs_are_deterministic(paper):
    a = run_inproc(only_s1(paper), TeacherConfig(), TELEOP, 1.0).student.trace.arrays()
    b = run_inproc(only_s1(paper), TeacherConfig(), TELEOP, 1.0).student.trace.arrays()
    assert np.array_equal(a["x"], b["x"]) and np.array_equal(a["f_ext"], b["f_ext"])


class CircleReference:
    """An autonomous reference drawing a circle (what a learned skill will provide)."""

    def __init__(self, centre, radius=0.05, omega=2.0):
        self.c, self.r, self.w, self.t = np.asarray(centre, float), radius, omega, 0.0

    def step(self, x, xd, f_ext, eta, dt):
        self.t += dt
        th = self.w * self.t
        x_ref = self.c + self.r * np.array([math.cos(th), math.sin(th), 0.0])
        xd_ref = self.r * self.w * np.array([-math.sin(th), math.cos(th), 0.0])
        xdd_ref = -self.r * self.w**2 * np.array([math.cos(th), math.sin(th), 0.0])
        return Reference(x_ref, xd_ref, xdd_ref, np.zeros(3), self.w)


def test_with_eta_one_the_teacher_follows_the_student(paper):
    scenario = parse_scenario(
        {
            "name": "hands-off",
            "center": [0.45, 0.0],
            "skill": [
                {
                    "name": "idle",
                    "omega": 1.0,
                    "demo": 1.0,
                    "hands_off": 10.0,
                    "x": {},
                    "y": {},
                    "fz": {},
                }
            ],
        },
        "test",
    )
    centre = np.array([0.45, 0.0, 0.25])  # in free air above the table
    pair = Pair(scenario, StudentConfig(eta=1.0, learn=False), reference=CircleReference(centre))
    pair.run(6.0)
    st, te = pair.student.trace.arrays(), pair.teacher.trace.arrays()
    late = st["t"] > 3.0
    # the SR runs its own reference: a 5 cm circle ...
    r = np.linalg.norm(st["x"][late, :2] - centre[:2], axis=1)
    assert np.abs(r - 0.05).max() < 0.01
    # ... and the hands-off TR is pulled along by the PD+ towards the SR (P1 (1)-(2))
    err = np.linalg.norm(te["x"][late] - te["x_s"][late], axis=1)
    assert np.sqrt(np.mean(err**2)) < 5e-3
    assert np.ptp(te["x"][late, 0]) > 0.08  # the TR really moves, it does not sit still


def test_link_loss_holds_the_student_and_silences_the_teacher_then_resumes(paper):
    pair = Pair(only_s1(paper))
    pair.run(4.0)
    pair.bus.connected = False  # the wire is cut at t = 4 s
    t_cut = 4.0
    pair.run(2.5)
    ev = pair.student.link.monitor.events
    assert [e for _, e in ev] == ["present", "lost"]
    assert ev[1][0] - t_cut <= 0.150  # detected within 150 ms
    st = pair.student.trace.arrays()
    after = (st["t"] >= ev[1][0]) & (st["t"] <= ev[1][0] + 2.0)
    drift = np.linalg.norm(st["x"][after] - st["x"][after][0], axis=1)
    assert drift.max() < 5e-3  # holds still, compliantly
    te = pair.teacher.trace.arrays()
    t_lost_teacher = pair.teacher.link.monitor.events[-1][0]
    quiet = te["t"] > t_lost_teacher + 1e-3
    assert np.all(te["f_render"][quiet] == 0.0)  # no remote force rendered
    pair.bus.connected = True  # back at t = 6.5 s
    pair.run(4.0)
    assert [e for _, e in pair.student.link.monitor.events] == ["present", "lost", "present"]
    st = pair.student.trace.arrays()
    resumed = st["t"] > 8.0
    err = np.linalg.norm(st["x"][resumed, :2] - st["x_t"][resumed, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) < 5e-3  # teleoperation resumed without a restart


def test_bad_messages_are_dropped_and_counted_and_never_reach_the_controller(paper):
    pair = Pair(only_s1(paper))
    student_end = pair.bus._boxes["student"]
    bad = [
        b"\x00\xff garbage",
        msgpack.packb({"v": SCHEMA_VERSION, "k": "teacher", "seq": 10**6}),  # fields missing
        encode(TeacherState(10**6, 0.0, np.full(3, np.nan), np.zeros(3), np.zeros(3))),
        encode(TeacherState(10**6, 0.0, np.array([50.0, 0, 0]), np.zeros(3), np.zeros(3))),
    ]

    seal = pair.teacher.link.auth.sealer.seal  # bad contents in valid frames reach the decoder

    def inject(k):
        if k % 97 == 0:
            student_end.extend(seal(p) for p in bad)
            student_end.extend(bad)  # unframed: dropped by the frame check
        if k % 101 == 0 and student_end:
            student_end.append(student_end[-1])  # the newest frame, twice
        if k % 103 == 0 and pair.student.link.last is not None:
            student_end.append(seal(encode(pair.student.link.last)))  # an old one, out of order

    pair.run(6.0, inject)
    net = pair.student.link.stats()
    assert net["rejected"] >= 4 * 61
    assert net["auth_failed"] >= 4 * 61 and net["replayed"] > 0 and net["reordered"] > 0
    assert net["counts"]["malformed"] > 0 and net["counts"]["non_finite"] > 0
    assert net["counts"]["out_of_range"] > 0 and net["counts"]["schema"] > 0
    tele = pair.student.report()["teleop"]
    assert tele["xy_rmse_m"] < 5e-3  # control never saw them
    assert not pair.student.report()["bounds"]["diverged"]


def test_student_holds_its_pose_while_no_teacher_ever_appears():
    bus = InprocBus()
    student = StudentStation(TELEOP, bus.end("student"))
    x0 = student.robot.x.copy()
    for _ in range(2000):
        student.tick()
    assert not student.link.present
    assert np.linalg.norm(student.robot.x - x0) < 1e-3


def test_the_student_learns_the_teleoperated_skill_online(paper):
    """The learner wired as the student's reference: from the SR's own motion and contact force
    under teleoperation (η = 0) it finds S1's frequency and plays its circle and force."""
    run = run_inproc(only_s1(paper), TeacherConfig(), StudentConfig(eta=0.0, learn=True), 14.0)
    tr = run.student.trace.arrays()
    late = tr["t"] > 10.0
    assert np.abs(tr["omega"][late] / 2.4 - 1.0).max() < 0.03
    r = np.linalg.norm(tr["x_ref"][late, :2] - np.array([0.45, 0.0]), axis=1)
    assert abs(r.mean() - 0.08) < 0.01  # the reference draws the demonstrated circle
    f = tr["f_ref"][late, 2]
    assert -14.0 < f.mean() < -10.0 and np.ptp(f) > 8.0  # and presses with its force profile
    assert run.student.report()["bad_references"] == 0


def test_for_a_moment_after_a_stall_eta_does_not_rise(paper):
    """A VM stall leaves tracking errors that are not the skill's: for 0.2 s the law does not
    judge confidence from them (I_s counts as at least 1), then it does again."""
    cfg = StudentConfig(learn=False, autonomy=AutonomyConfig(eta0=0.5))
    pair = Pair(only_s1(paper), cfg)
    pair.run(0.52)  # coupled after the 0.5 s ramp: the law moves η
    eta = pair.student.eta
    assert eta != 0.5 and pair.student.autonomy.terms.I_s < 1.0
    pair.student.coast(90)  # the world runs on under the last torque, as in a 90 ms stall
    pair.teacher.coast(90)
    pair.run(0.1)
    assert pair.student.eta <= eta and pair.student.autonomy.terms.I_s >= 1.0  # held ...
    after = []
    pair.run(0.3, on_tick=lambda k: after.append(pair.student.autonomy.terms.I_s))
    assert min(after[:95]) >= 1.0  # ... until 0.2 s after the stall ...
    assert min(after[100:]) < 1.0  # ... then the errors count again (they are below 1 at times)


def eta_under_stalls(paper, stall_every: int | None, ticks: int = 3000):
    """η of an autonomous student (η0 = 1, holding its pose) while the operator demonstrates
    S1, the student coasting 10 ms in every ``stall_every`` ticks (None: never)."""
    cfg = StudentConfig(learn=False, autonomy=AutonomyConfig(eta0=1.0))
    pair = Pair(only_s1(paper), cfg)
    pair.run_with_student_stalls(ticks, stall_every, 10)
    return pair.student.trace.arrays()


def test_the_operator_takes_the_lead_from_a_student_stalling_all_the_time(paper):
    """Coasting 10 ms in every 60 ms, the student is always within a stall's hold; the
    operator pushing the handle must get the lead at least as readily as without the stalls.
    Holding η whole after each stall, it stayed at 1 for good (seen over Zenoh under load: an
    operator pushing 60 N ignored for 2.4 s, then a 460 N contact when η let go)."""
    calm, stalled = eta_under_stalls(paper, None), eta_under_stalls(paper, 60)
    assert np.linalg.norm(calm["f_h"], axis=1).max() > 25.0  # the operator pushes past λ1
    assert calm["eta"].min() < 0.8
    late = stalled["t"] > 1.0
    eta_calm = np.interp(stalled["t"][late], calm["t"], calm["eta"])
    assert (stalled["eta"][late] <= eta_calm + 0.05).all()  # the lead as readily as calm
    assert stalled["eta"][late].min() < 0.8
    # and η, never judged confident through the stalls, never rises
    assert (np.diff(stalled["eta"]) <= 0.0).all()


def test_the_student_learns_the_right_frequency_while_coasting_through_stalls(paper):
    """The student coasts through a 60 ms stall every 0.6 s (9% of its ticks, as a loaded VM
    does) while the teacher runs on: the learner still finds S1's Ω. It used to learn the
    ticks it ran, not the time that passed: Ω 11% high, and the circle drawn that much faster."""
    pair = Pair(only_s1(paper), StudentConfig(eta=0.0, learn=True))
    student = pair.student
    missed = pair.run_with_student_stalls(12_000, 600, 60)
    assert missed > 0.08 * student.k
    assert student.link.present  # a 60 ms stall is not a lost peer
    tr = student.trace.arrays()
    late = tr["t"] > 9.0
    assert np.abs(tr["omega"][late] / 2.4 - 1.0).max() < 0.03
