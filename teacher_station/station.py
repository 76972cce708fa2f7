"""The teacher station: the teacher robot (TR) held by the scripted operator, rendering the
student's contact force and, as η rises, the PD+ pull towards the student (P1 (1)-(2)).

The scenario clock starts when the student first appears. While the student is absent the TR
renders nothing and softly holds the pose where the link was lost; when it is back, rendering
ramps in again without any restart.
"""

from __future__ import annotations

import numpy as np

from common.loop import SectionTimer
from common.messages import StudentState, TeacherState
from common.robot import Robot
from common.scenario import Scenario
from common.station_base import Divergence, PeerLink, StationClock
from common.task_control import InertiaShaper
from common.trace import Trace
from common.transport import Transport
from teacher_station.config import TeacherConfig
from teacher_station.controller import hold_force, teacher_force
from teacher_station.operator import ScriptedOperator

SECTIONS = ("physics", "dynamics", "control", "messaging", "logging")
PHYSICS, DYNAMICS, CONTROL, MESSAGING, LOGGING = range(len(SECTIONS))
STUDENT_IDLE = StudentState(
    0, 0.0, np.zeros(3), np.zeros(3), np.zeros(3), 0.0, np.zeros(3), np.zeros(3), 0.0
)


class TeacherStation(StationClock):
    role = "teacher"

    def __init__(
        self,
        cfg: TeacherConfig,
        scenario: Scenario,
        transport: Transport,
        trace_capacity: int = 360_000,
    ) -> None:
        self.cfg = cfg
        self.scenario = scenario
        start = (scenario.center[0], scenario.center[1], cfg.start_z_m)
        self.robot = Robot(cfg.panda, cfg.scene, cfg.posture, start)
        self.dt = self.robot.dt
        self.k = 0
        self.clock_origin = 0.0  # see clock()
        self.timer = SectionTimer(SECTIONS)
        self.link = PeerLink(self.role, transport, cfg.link, cfg.limits, self.clock)
        self.operator = ScriptedOperator(scenario, cfg.operator)
        self.scenario_t0: float | None = None  # sim time the scenario started (student seen)
        self.scenario_t0_clock: float | None = None  # the same instant on the station clock
        self.x_hold = self.robot.x.copy()
        self.divergence = Divergence(np.array(start))
        self.f_h = np.zeros(3)
        self._coasted = 0  # ticks coasted through since the last tick
        self.shaper = InertiaShaper(cfg.shaping, self.dt, self.robot.xd)
        every = max(1, round(1.0 / (cfg.trace_hz * self.dt)))
        self.trace = Trace(
            {
                "t": 1,
                "t_clock": 1,
                "x": 3,
                "x_s": 3,
                "f_h": 3,
                "f_ext_s": 3,
                "f_render": 3,
                "present": 1,
                "eta": 1,
                "skill": 1,
            },
            every,
            trace_capacity,
        )

    def scenario_time(self) -> float | None:
        return None if self.scenario_t0 is None else self.sim_time() - self.scenario_t0

    def tick(self) -> None:
        robot, link, timer = self.robot, self.link, self.timer
        timer.start()
        robot.sense()
        timer.lap(DYNAMICS)
        event = link.poll()
        timer.lap(MESSAGING)
        if event == "present" and self.scenario_t0 is None:
            self.scenario_t0 = self.sim_time()
            self.scenario_t0_clock = self.clock()
        if event == "lost":
            self.x_hold = robot.x.copy()
        x, xd = robot.x, robot.xd
        t_scn = self.scenario_time()
        op = self.operator.step(t_scn if t_scn is not None else -1.0, x, xd)
        self.f_h = op.f_h
        student = link.last if link.present else STUDENT_IDLE
        w = link.coupling()
        if w > 0.0:
            u_remote = teacher_force(
                student.eta,
                link.held_position(student),
                student.xd,
                student.f_ext,
                x,
                xd,
                self.cfg.pd_plus,
                self.cfg.render_gain,
            )
            u = u_remote
            if w < 1.0:  # ramping in: blend from the safe hold
                u = u + (1.0 - w) * (hold_force(self.x_hold, x, xd, self.cfg.hold) - u)
        else:
            u_remote = np.zeros(3)
            u = hold_force(self.x_hold, x, xd, self.cfg.hold)
        # the handle as a light, decoupled mass (its acceleration over any ticks coasted through)
        u = u + self.shaper.step(robot.dyn, xd, (1 + self._coasted) * self.dt)
        self._coasted = 0
        robot.command(u)
        timer.lap(CONTROL)
        link.publish(self._message)
        timer.lap(MESSAGING)
        self.divergence.check(x, op.f_h)
        if self.trace.due():
            self.trace.record(
                t=self.sim_time(),
                t_clock=self.clock(),
                x=x,
                x_s=student.x,
                f_h=op.f_h,
                f_ext_s=student.f_ext,
                f_render=w * u_remote,
                present=float(link.present),
                eta=student.eta,
                skill=float(op.skill),
            )
        timer.lap(LOGGING)
        robot.apply_tool_force(op.f_h)  # the operator's hand is part of the simulated world
        robot.step()
        timer.lap(PHYSICS)
        timer.end()
        self.k += 1

    def coast(self, n: int) -> None:
        self.robot.coast(n)
        self.k += n
        self._coasted += n

    def _message(self, seq: int, t: float) -> TeacherState:
        return TeacherState(seq, t, self.robot.x, self.robot.xd, self.f_h)

    def report(self) -> dict:
        return {
            "role": self.role,
            "sim_s": self.sim_time(),
            "scenario_t0_s": self.scenario_t0,
            "scenario_t0_clock": self.scenario_t0_clock,
            "network": self.link.stats(),
            "bounds": self.divergence.summary(),
            "sections_us": self.timer.summary_us(),
        }

    def close(self) -> None:
        self.link.transport.close()
