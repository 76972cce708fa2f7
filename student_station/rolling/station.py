"""The rolling student station (P2): phases of a rolling scenario, run as the teacher announces
them, on the student robot with its rolling pin.

Each phase begins when the teacher's message names it: a fresh piece of the phase's dough is
put on the table, the reference is chosen by the phase's control (P2 §IV): the teacher's handle
(teleoperation: x-y follow it, the hand's force presses), the learned stroke with the hand's
force (force teleoperation), the learned skill (autonomous), or the skill with the operator's
correction (shared: P2 (21)-(22), H learned by LWPR while γ = 1). The arm lands, rolls and
retreats (:class:`RollingArm`); at the phase's end the demonstrations are learned and the
skills saved, and the student reports the phase done.
"""

from __future__ import annotations

import threading

import numpy as np

from common.errors import StationError
from common.loop import SectionTimer
from common.rolling_messages import RollingStudentState, RollingTeacherState
from common.rolling_spec import Control, RollingScenario
from common.station_base import PeerLink, StationClock
from common.trace import Trace
from common.transport import Transport
from netem.model import Impairment
from student_station.correction import SharedControl
from student_station.rolling.arm import RollingArm
from student_station.rolling.config import RollingStudentConfig
from student_station.rolling.controller import Stage
from student_station.rolling.phase import PhaseRun, finish_phase, reference_for

SECTIONS = ("physics", "control", "messaging", "logging")
PHYSICS, CONTROL, MESSAGING, LOGGING = range(len(SECTIONS))
CONTROLS = tuple(Control)
# LWPR learns H at 250 Hz: with its forgetting (λ → 0.9995) a field then remembers about two
# strokes of corrections; at 1 kHz it would follow the operator within half a stroke, and the
# operator's correction and the learner's would chase each other
LEARN_EVERY = 4
TRACE = {
    "t": 1, "t_clock": 1, "phase": 1, "stage": 1, "stroke": 1, "sphase": 1, "beta": 1,
    "f_kf": 3, "f_raw": 3, "f_true": 3, "x": 3, "x_d": 3, "f_d": 1, "u": 3, "gamma": 1, "u_dev": 3,
    "delta_n": 1, "h_n": 1, "thickness": 1, "sinkage": 1,
}  # fmt: skip


class RollingStudentStation(StationClock):
    role = "student"

    def __init__(
        self,
        cfg: RollingStudentConfig,
        scenario: RollingScenario,
        transport: Transport,
        impairment: Impairment | None = None,
        trace_capacity: int = 400_000,
        dashboard=None,
    ) -> None:
        self.cfg, self.scenario = cfg, scenario
        self.arm = RollingArm(cfg.arm_for(scenario), scenario.center, cfg.hover_above(scenario, 0))
        self.dt = self.arm.dt
        self.k, self.clock_origin = 0, 0.0
        self.timer = SectionTimer(SECTIONS)
        self.link = PeerLink(
            self.role, transport, cfg.link, cfg.limits, self.clock, impairment, protocol="rolling_"
        )
        self.skills: dict = {}  # name → CompliantSkill, learned or loaded
        self.saved: dict[str, str] = {}  # name → file
        self.phases: list[dict] = []  # the figures of each finished phase
        self.run: PhaseRun | None = None
        self.index = -1  # the phase being worked on
        self.shared = SharedControl()
        self.refused: str | None = None  # why the teacher's scenario is not ours
        self.trace = Trace(TRACE, max(1, round(1.0 / (cfg.trace_hz * self.dt))), trace_capacity)
        self.u_dev = np.zeros(3)  # the operator's device output u (P2 (22)), as received
        self._x_hold = self.arm.robot.x.copy()
        self._finishing: tuple[threading.Thread, list] | None = None  # a phase's end, learning
        self.dashboard = None  # Rerun logging (common.dashboard_rolling), decimated; it only reads
        if dashboard is not None:  # imported only then: it loads rerun
            from student_station.rolling.dashboard_feed import StudentDashboardFeed

            self.dashboard = StudentDashboardFeed(dashboard, scenario, self.dt)

    # -- one tick ---------------------------------------------------------------------------
    def tick(self) -> None:
        timer, arm = self.timer, self.arm
        timer.start()
        self.link.poll()
        timer.lap(MESSAGING)
        teacher = self.link.last if self.link.present else None
        if teacher is not None:
            self._follow(teacher)
        t = self.sim_time()
        run = self.run
        if run is not None and arm.control.stage != Stage.DONE:
            self._roll(run, teacher, t)
        else:
            arm.tick(t, self._x_hold, np.zeros(3), np.zeros(3), np.zeros(3))
        if run is not None and arm.control.stage == Stage.DONE and not run.finished:
            self._finish(run)
        timer.lap(CONTROL)
        self.link.publish(self._message)
        timer.lap(MESSAGING)
        if self.trace.due():
            self._record(t)
        if self.dashboard is not None:
            self.dashboard(self, t)
        timer.lap(LOGGING)
        timer.end()
        self.k += 1

    def _finish(self, run: PhaseRun) -> None:
        """The phase's end: learn its demonstrations, save its skill, record its figures; on
        a thread in real time (the loop keeps its rate; the phase counts as done, and the
        next one can start, once it has returned), in the tick in lockstep (deterministic)."""
        if not self.cfg.learn_in_background:
            self.phases.append(finish_phase(self, run))
            run.finished = True
        elif self._finishing is None:
            done: list[dict] = []
            worker = threading.Thread(target=lambda: done.append(finish_phase(self, run)))
            worker.start()
            self._finishing = (worker, done)
        elif not self._finishing[0].is_alive():
            worker, done = self._finishing
            worker.join()
            self._finishing = None
            if not done:
                raise StationError(f"student: learning phase {run.spec.name!r} failed")
            self.phases.append(done[0])
            run.finished = True

    def _follow(self, teacher: RollingTeacherState) -> None:
        """Start the phase the teacher announces, once the current one is done."""
        if int(teacher.scn) != self.scenario.crc:
            if self.refused is None:
                self.refused = (
                    f"the teacher runs another scenario (CRC {int(teacher.scn):08x}, "
                    f"ours {self.scenario.crc:08x} from {self.scenario.path})"
                )
            return
        p = int(round(teacher.phase))
        busy = self.run is not None and not self.run.finished
        if p > self.index and not busy and p < len(self.scenario.phases):
            self._start_phase(p)

    def _start_phase(self, p: int) -> None:
        spec = self.scenario.phases[p]
        self.index = p
        self.run = reference_for(self, spec, p)
        self.arm.place(self.scenario.doughs[spec.dough])
        self.arm.start(self.sim_time(), self.cfg.hover_above(self.scenario, p))
        self.shared.reset()

    def _roll(self, run: PhaseRun, teacher: RollingTeacherState | None, t: float) -> None:
        """One tick of the phase's roll with its reference (and the teacher's inputs)."""
        ctl = self.arm.control
        ref = run.ref_at_start
        control = run.spec.control
        gamma = 0
        if teacher is not None:
            gamma = int(round(teacher.gamma))
            self.u_dev[:] = teacher.u
        if ctl.stage == Stage.TRANSITION_IN:
            ref = run.landing(teacher)
        elif ctl.rolling:
            if control == Control.SHARED:
                run.source.player.gamma = gamma
                ctl.operator_in_loop = gamma == 1
                dy = self.shared.step(np.zeros(3), self.u_dev, gamma, self.dt)
                run.source.delta_y = float(dy[2])  # P2 (21): f_d = f_n + δy
            ref = run.reference(t - ctl.t_roll, teacher)
            if ref.done or (run.ends_with_teacher and teacher is not None and teacher.done > 0.5):
                ctl.end_roll(t)
        self.arm.tick(t, ref.x, ref.xd, ref.xdd, ref.f)
        run.record(self, ref, gamma)
        if control == Control.SHARED and ctl.stage == Stage.ROLL and self.k % LEARN_EVERY == 0:
            # P2's target, "the corrected contact force" minus the nominal, taken as the
            # corrected reference the force loop holds: the measured force would also teach
            # the learner the loop's tracking errors and the pin's lift-offs
            run.source.player.train(float(ctl.f_d[2]))

    # -- messages, trace, report ----------------------------------------------------------------
    def _message(self, seq: int, t: float) -> RollingStudentState:
        arm, run = self.arm, self.run
        ctl = arm.control
        stroke, sphase, delta, h = -1.0, 0.0, 0.0, 0.0
        if run is not None and ctl.stage in (Stage.ROLL, Stage.TRANSITION_OUT):
            stroke, sphase = float(run.last.stroke), float(run.last.phase)
        if run is not None and run.spec.control == Control.SHARED:
            delta = float(self.shared.delta_y[2])
            h = float(run.source.player.coupling.delta(run.source.player.x_phase))
        stage = Stage.DONE if run is None else ctl.stage
        if run is not None and stage == Stage.DONE and not run.finished:
            stage = Stage.RETREAT  # done once its demonstrations are learned
        return RollingStudentState(
            seq, t, arm.robot.x.copy(), arm.robot.xd.copy(), ctl.kf.f.copy(), float(self.index),
            float(stage), stroke, sphase, ctl.beta,
            delta, h, run.dough_view(arm) if run is not None else np.zeros(3),
        )  # fmt: skip

    def _record(self, t: float) -> None:
        arm, run = self.arm, self.run
        ctl = arm.control
        ref = run.last if run is not None else None
        view = run.dough_view(arm) if run is not None else np.zeros(3)
        self.trace.record(
            t=t, t_clock=self.clock(), phase=self.index, stage=int(ctl.stage),
            stroke=ref.stroke if ref is not None and ctl.rolling else -1,
            sphase=ref.phase if ref is not None else 0.0, beta=ctl.beta, f_kf=ctl.kf.f,
            f_raw=arm.f_raw, f_true=arm.f_true, x=arm.robot.x,
            x_d=ref.x if ref is not None else arm.robot.x,
            f_d=ref.f[2] if ref is not None else 0.0, u=arm.u_task,
            gamma=run.gamma if run is not None else 0, u_dev=self.u_dev,
            delta_n=float(self.shared.delta_y[2]), h_n=run.h_now() if run is not None else 0.0,
            thickness=view[1], sinkage=view[0],
        )  # fmt: skip

    def coast(self, n: int, braked: int = 0) -> None:
        """Periods the real-time loop skipped: the world advances under the last command."""
        self.arm.robot.coast(n, braked)
        self.k += n + braked

    @property
    def finished(self) -> bool:
        """Every phase of the scenario is done."""
        return len(self.phases) == len(self.scenario.phases)

    def check(self) -> None:
        if self.refused is not None:
            raise StationError(f"student: {self.refused}")

    def report(self) -> dict:
        return {
            "role": self.role,
            "phases": self.phases,
            "library": dict(self.saved),
            "network": self.link.stats(),
            "safety": self.arm.safety.summary(),
            "refused": self.refused,
        }
