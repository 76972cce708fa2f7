"""The rolling teacher station (P2): the teacher arm as the haptic device of a rolling scenario.

The scenario starts when the student first appears: the teacher announces phase 0, and each
next phase once the student reports the current one done. The scripted operator holds the
handle (:class:`RollingOperator`); while the operator is in the loop (teleoperation, force
teleoperation, shared control) the arm renders the student's contact force, P2 (5); in
autonomous phases the released handle is held softly where it was let go. The operator's force,
the correction button γ and the device output u go to the student.
"""

from __future__ import annotations

import numpy as np

from common.dashboard import delay_ms
from common.loop import SectionTimer
from common.robot import Robot
from common.rolling_messages import RollingStudentState, RollingTeacherState
from common.rolling_spec import Control, RollingScenario
from common.safety import Safety, log_crossings
from common.station_base import PeerLink, StationClock
from common.task_control import hold_force
from common.trace import Trace
from common.transport import Transport
from netem.model import Impairment
from teacher_station.config import TeacherConfig
from teacher_station.rolling.haptic import HapticConfig, render_feedback
from teacher_station.rolling.operator import RollingOperator, TeleopStage

SECTIONS = ("physics", "control", "messaging", "logging")
PHYSICS, CONTROL, MESSAGING, LOGGING = range(len(SECTIONS))
DONE_STAGE = 6  # the student's Stage.DONE
CONTROLS = tuple(Control)
TRACE = {
    "t": 1, "t_clock": 1, "phase": 1, "x": 3, "f_h": 3, "f_m": 3, "f_e": 3, "gamma": 1,
    "u": 3, "present": 1,
}  # fmt: skip


class RollingTeacherStation(StationClock):
    role = "teacher"

    def __init__(
        self,
        cfg: TeacherConfig,
        scenario: RollingScenario,
        transport: Transport,
        haptic: HapticConfig | None = None,
        impairment: Impairment | None = None,
        trace_capacity: int = 400_000,
        pause_s: float = 0.5,
        dashboard=None,
    ) -> None:
        self.cfg, self.scenario = cfg, scenario
        self.haptic = haptic if haptic is not None else HapticConfig()
        start = (scenario.center[0], scenario.center[1], cfg.start_z_m)
        self.robot = Robot(cfg.panda, cfg.scene, cfg.posture, start)
        self.dt = self.robot.dt
        self.k, self.clock_origin = 0, 0.0
        self.timer = SectionTimer(SECTIONS)
        self.link = PeerLink(
            self.role, transport, cfg.link, cfg.limits, self.clock, impairment, protocol="rolling_"
        )
        self.safety = Safety(cfg.safety, start, *self.robot.dyn.joint_limits)
        self.index = -1  # the phase announced
        self.operator: RollingOperator | None = None
        self.pause_s = pause_s
        self._t_next: float | None = None  # when the next phase is announced
        self.x_hold = self.robot.x.copy()
        self.f_h, self.f_m, self.u = np.zeros(3), np.zeros(3), np.zeros(3)
        self.gamma = 0
        self.operator_figures: list[dict] = []
        self.trace = Trace(TRACE, max(1, round(1.0 / (cfg.trace_hz * self.dt))), trace_capacity)
        self.dashboard = dashboard  # Rerun logging (common.dashboard_rolling), decimated

    @property
    def finished(self) -> bool:
        return self.index >= len(self.scenario.phases)

    def tick(self) -> None:
        robot, link, timer = self.robot, self.link, self.timer
        timer.start()
        robot.sense()
        link.poll()
        timer.lap(MESSAGING)
        student = link.last if link.present else None
        t = self.sim_time()
        self._schedule(student, t)
        u = self._control(student, t)
        crossed = self.safety.step(
            t, self.dt, robot.x, robot.xd, self.f_h, robot.q, robot.dq, robot.clamped
        )
        if crossed:
            log_crossings(self.role, crossed, self.safety, t)
        robot.command(self.safety.blend(u, robot.x, robot.xd))
        timer.lap(CONTROL)
        link.publish(self._message)
        timer.lap(MESSAGING)
        if self.trace.due():
            self._record(t, student)
        if self.dashboard is not None:
            self._log_dashboard(t)
        timer.lap(LOGGING)
        robot.apply_tool_force(self.f_h)  # the operator's hand is part of the simulated world
        robot.step()
        timer.lap(PHYSICS)
        timer.end()
        self.k += 1

    def _schedule(self, student: RollingStudentState | None, t: float) -> None:
        """Phase 0 when the student first appears; the next once it reports this one done."""
        if student is None or self.finished:
            return
        if self.index < 0:
            self._announce(0, t)
            return
        done = int(round(student.phase)) == self.index and student.stage >= DONE_STAGE
        if done and self._t_next is None:
            self._t_next = t + self.pause_s
            if self.operator is not None:
                self.operator_figures.append(
                    {"phase": self.scenario.phases[self.index].name,
                     "effort_n_per_stroke": list(self.operator.effort_per_stroke()),
                     "gamma_fraction": self.operator.gamma_fraction()}
                )  # fmt: skip
        if self._t_next is not None and t >= self._t_next:
            self._announce(self.index + 1, t)

    def _announce(self, p: int, t: float) -> None:
        self.index, self._t_next = p, None
        self.x_hold[:] = self.robot.x
        if self.finished:
            self.operator = None
            return
        scn = self.scenario
        self.operator = RollingOperator(scn.operator, scn.stroke, scn.phases[p], scn.center)
        self.operator.start(t, self.robot.x)

    def _control(self, student: RollingStudentState | None, t: float) -> np.ndarray:
        """The hand's force (for the world) and the arm's command: P2 (5) while the operator
        is in the loop, a soft hold of the released handle otherwise."""
        robot, op = self.robot, self.operator
        f_e = student.f_kf if student is not None else np.zeros(3)
        coupled = op is not None and op.phase.control != Control.AUTONOMOUS
        w = self.link.coupling()
        if coupled and student is not None:
            render_feedback(f_e, robot.xd, self.haptic, out=self.f_m)
            self.f_m *= w
        else:
            self.f_m[:] = 0.0
        if op is not None:
            stage = int(round(student.stage)) if student is not None else 0
            stroke = int(round(student.stroke)) if student is not None else -1
            sphase = float(student.sphase) if student is not None else 0.0
            act = op.step(t, self.dt, robot.x, robot.xd, self.f_m, (stage, stroke, sphase))
            self.f_h[:], self.u[:], self.gamma = act.f_h, act.u, act.gamma
        else:
            self.f_h[:], self.u[:], self.gamma = 0.0, 0.0, 0
        if not coupled:  # the released handle comes to rest where it was let go
            return hold_force(self.x_hold, robot.x, robot.xd, self.cfg.hold)
        self.x_hold[:] = robot.x
        return self.f_m.copy()

    def _message(self, seq: int, t: float) -> RollingTeacherState:
        op = self.operator
        phases = self.scenario.phases
        phase = phases[self.index] if 0 <= self.index < len(phases) else None
        mode = CONTROLS.index(phase.control) if phase is not None else 0
        done = (
            op is not None
            and op.phase.control == Control.TELEOPERATION
            and (op.teleop_stage >= TeleopStage.LIFT)
        )
        index = min(self.index, len(self.scenario.phases))
        return RollingTeacherState(
            seq, t, self.robot.x.copy(), self.robot.xd.copy(), self.f_h.copy(), float(mode),
            float(self.gamma), self.u.copy(), float(index), float(self.scenario.crc), float(done),
        )  # fmt: skip

    def _record(self, t: float, student: RollingStudentState | None) -> None:
        self.trace.record(
            t=t, t_clock=self.clock(), phase=self.index, x=self.robot.x, f_h=self.f_h,
            f_m=self.f_m, f_e=student.f_kf if student is not None else np.zeros(3),
            gamma=self.gamma, u=self.u, present=float(student is not None),
        )  # fmt: skip

    def _log_dashboard(self, t: float) -> None:
        """The dashboard's signals at its rates: the rendered force, the hand's press, γ and
        the device output u (in the order of ``ROLLING_TEACHER_SCALARS``), the arm."""
        log, k = self.dashboard, self.k
        if log.due_scalar(k):
            delay = self.link.delay_s
            row = [float(self.f_m[1]), float(self.f_m[2]), float(self.f_h[2]), float(self.gamma)]
            row += [float(self.u[2]), delay_ms(delay)]
            log.scalars(t, None, [*row, float(self.link.gaps)])
        if log.due_spatial(k):
            log.arm(t, None, self.robot.dyn.skeleton(), self.robot.x, self.f_m, q=self.robot.q)

    def coast(self, n: int, braked: int = 0) -> None:
        """``n`` ticks missed under the last torque, then ``braked`` with the arm braked (and the
        hand's force off, :meth:`Robot.coast`)."""
        self.robot.coast(n, braked)
        self.k += n + braked

    def report(self) -> dict:
        return {
            "role": self.role,
            "phases_announced": self.index,
            "operator": self.operator_figures,
            "network": self.link.stats(),
            "safety": self.safety.summary(),
        }
