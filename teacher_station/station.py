"""The teacher station: the teacher robot (TR) held by the scripted operator, rendering the
student's contact force and, as η rises, the PD+ pull towards the student (P1 (1)-(2)).

The scenario clock starts when the student first appears. While the student is absent the TR
renders nothing and softly holds the pose where the link was lost; when it is back, rendering
ramps in again without any restart.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from common.dashboard import delay_ms
from common.loop import SectionTimer
from common.messages import StudentState, TeacherState
from common.passivity import TeacherPassivity
from common.reach import check_reach
from common.robot import Robot
from common.safety import ReleaseBrake, Safety, log_crossings
from common.scenario import Scenario
from common.station_base import Divergence, PeerLink, StationClock
from common.task_control import InertiaShaper, inertial_wrench
from common.trace import Trace
from common.transport import Transport
from netem.model import Impairment
from teacher_station.config import TeacherConfig
from teacher_station.controller import command, gains_vector, render_force
from teacher_station.operator import OperatorOutput, ScriptedOperator

if TYPE_CHECKING:
    from common.dashboard_logger import StationLogger

CONTACT_FADE_N = 2.0  # rendered force over which the delay damping fades in
SECTIONS = ("physics", "dynamics", "control", "messaging", "logging")
PHYSICS, DYNAMICS, CONTROL, MESSAGING, LOGGING = range(len(SECTIONS))
STUDENT_IDLE = StudentState(
    0, 0.0, np.zeros(3), np.zeros(3), np.zeros(3), 0.0, np.zeros(3), np.zeros(3), 0.0
)
ZERO3 = np.zeros(3)


class TeacherStation(StationClock):
    role = "teacher"

    def __init__(
        self,
        cfg: TeacherConfig,
        scenario: Scenario,
        transport: Transport,
        trace_capacity: int = 360_000,
        impairment: Impairment | None = None,
        dashboard: StationLogger | None = None,
    ) -> None:
        self.cfg = cfg
        self.scenario = scenario
        start = (scenario.center[0], scenario.center[1], cfg.start_z_m)
        self.robot = Robot(cfg.panda, cfg.scene, cfg.posture, start)
        check_reach(scenario, start[2], cfg.safety.reach_fraction, dyn=self.robot.dyn)
        self.dt = self.robot.dt
        self.k = 0
        self.clock_origin = 0.0  # see clock()
        self.timer = SectionTimer(SECTIONS)
        self.link = PeerLink(self.role, transport, cfg.link, cfg.limits, self.clock, impairment)
        self.operator = ScriptedOperator(scenario, cfg.operator)
        self.scenario_t0: float | None = None  # sim time the scenario started (student seen)
        self.scenario_t0_clock: float | None = None  # the same instant on the station clock
        self.x_hold = self.robot.x.copy()
        self.divergence = Divergence(np.array(start))
        self.safety = Safety(cfg.safety, start, *self.robot.dyn.joint_limits)
        self.release = ReleaseBrake(cfg.release)
        self.f_h = np.zeros(3)
        self._coasted = 0  # ticks coasted through since the last tick
        self.shaper = InertiaShaper(cfg.shaping, self.dt, self.robot.xd)
        self.tdpa = TeacherPassivity(cfg.tdpa)
        # the safe hold is compliant until the student is first there; from its first loss on it
        # stands in for the contact it rendered, stiff along the normal (cfg.hold_normal)
        self._gains = gains_vector(cfg.pd_plus, cfg.hold, cfg.hold)
        self._gains_lost = gains_vector(cfg.pd_plus, cfg.hold, cfg.hold_normal)
        self.dashboard = dashboard  # Rerun logging (common.dashboard_logger), decimated and batched
        self.delay_damping = 0.0  # N s/m, see TdpaConfig.delay_damping_n_m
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
                "tdpa_e_in": 1,
                "tdpa_e_out": 1,
                "tdpa_observed": 1,
                "tdpa_alpha": 1,
                "delay_damping": 1,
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
        self._on_link_event(event)
        x, xd = robot.x, robot.xd
        t_scn = self.scenario_time()
        op = self.operator.step(t_scn if t_scn is not None else -1.0, x, xd)
        self.f_h = op.f_h
        student = link.last if link.present else STUDENT_IDLE
        w = link.coupling()
        u_remote = np.zeros(3)
        u = self._control_force(student, op.f_h, w, x, xd, u_remote)
        coriolis = self._add_handle_dynamics(u, xd)
        # a released handle is braked as far as the student does not lead it
        d_release = self.release.step(op.f_h, student.eta * w, self.dt)
        if d_release > 0.0:
            u -= d_release * xd
        self._command_safely(u, u_remote, coriolis, x, xd)
        timer.lap(CONTROL)
        link.publish(self._message)
        timer.lap(MESSAGING)
        self.divergence.check(x, op.f_h)
        if self.trace.due():
            self._record_trace(student, op, u_remote, x)
        if self.dashboard is not None:
            self._log_dashboard(self.dashboard, x, op, u_remote)
        timer.lap(LOGGING)
        robot.apply_tool_force(op.f_h)  # the operator's hand is part of the simulated world
        robot.step()
        timer.lap(PHYSICS)
        timer.end()
        self.k += 1

    def _on_link_event(self, event: str | None) -> None:
        """Start the scenario when the student first appears; hold the pose where it is lost."""
        link = self.link
        if event == "present" and self.scenario_t0 is None:
            self.scenario_t0 = self.sim_time()
            self.scenario_t0_clock = self.clock()
        if event == "lost":
            self.x_hold = self.robot.x.copy()
            self._gains = self._gains_lost
        elif event == "present":  # observe the channel's energy from the peer's first message
            self.tdpa.port.restart(link.last.e_in)

    def _control_force(
        self,
        student: StudentState,
        f_h: np.ndarray,
        w: float,
        x: np.ndarray,
        xd: np.ndarray,
        u_remote: np.ndarray,
    ) -> np.ndarray:
        """The TR's force while coupled (its rendered part into ``u_remote``), else the hold."""
        if w > 0.0:
            link, u = self.link, np.empty(3)
            # the rendered contact (ramped in with the coupling) through the passivity controller
            f_render = self.tdpa.step(
                w * render_force(student.f_ext, self.cfg.render_gain), f_h, xd, student.e_in,
                self.dt,
            )  # fmt: skip
            # first order: with the student's (8) also predicting to second order, the round
            # trip carried twice the lead, and at 100 ms the scenario diverged at a handover
            x_s = link.held_position(student, self.cfg.pull_prediction_s)
            # a damper on the handle against the delayed contact's negative damping (TDPA on)
            delay = link.delay_s
            self.delay_damping = self.tdpa.delay_damping(None if delay is None else 2.0 * delay)
            command(
                student.eta, w, x_s, student.xd, f_render, self.delay_damper(f_render),
                self.cfg.floor_m, x, xd, self.x_hold, self._gains, u_remote, u,
            )  # fmt: skip
            return u
        u = np.empty(3)  # uncoupled (w = 0): the safe hold alone, through the same kernel
        command(0.0, 0.0, x, ZERO3, ZERO3, 0.0, 0.0, x, xd, self.x_hold, self._gains, u_remote, u)
        return u

    def _add_handle_dynamics(self, u: np.ndarray, xd: np.ndarray) -> np.ndarray:
        """Add the handle's shaping and Coriolis forces to ``u``; returns the Coriolis wrench."""
        robot = self.robot
        # the handle as a light, decoupled mass (its acceleration over any ticks coasted
        # through), free of the arm's task-space Coriolis and centrifugal forces: the free arm
        # moves along joint-space paths, ẍ = Λ⁻¹f + J̇q̇, which pushed the handle up and down
        # by velocity products (2ω, 4ω of the motion) into the rendered contact
        u += self.shaper.step(robot.dyn, xd, (1 + self._coasted) * self.dt)
        coriolis = inertial_wrench(robot.dyn, ZERO3)  # −Λ₆ J̇q̇
        u += coriolis[:3]
        self._coasted = 0
        return coriolis

    def _command_safely(
        self,
        u: np.ndarray,
        u_remote: np.ndarray,
        coriolis: np.ndarray,
        x: np.ndarray,
        xd: np.ndarray,
    ) -> None:
        """Command ``u`` and the Coriolis moment through the safety layer, stepped first."""
        robot, safety = self.robot, self.safety
        crossed = safety.step(
            self.sim_time(), self.dt, x, xd, u_remote, robot.q, robot.dq, robot.clamped
        )
        if crossed:
            log_crossings(self.role, crossed, safety, self.sim_time())
        robot.command(safety.blend(u, x, xd), (1.0 - safety.weight) * coriolis[3:])

    def _record_trace(
        self, student: StudentState, op: OperatorOutput, u_remote: np.ndarray, x: np.ndarray
    ) -> None:
        """One row of the trace."""
        self.trace.record(
            t=self.sim_time(),
            t_clock=self.clock(),
            x=x,
            x_s=student.x,
            f_h=op.f_h,
            f_ext_s=student.f_ext,
            f_render=u_remote,
            present=float(self.link.present),
            eta=student.eta,
            skill=float(op.skill),
            tdpa_e_in=self.tdpa.port.e_in,
            tdpa_e_out=self.tdpa.port.e_out,
            tdpa_observed=self.tdpa.port.observed_j,
            tdpa_alpha=self.tdpa.alpha,
            delay_damping=self.delay_damping,
        )

    def _log_dashboard(
        self, log: StationLogger, x: np.ndarray, op: OperatorOutput, f_remote: np.ndarray
    ) -> None:
        """The dashboard's signals at its rates; the arm with the operator's hand on it."""
        k, t, f_h = self.k, self.sim_time(), op.f_h
        if log.due_scalar(k):
            delay = self.link.delay_s
            # in the order of common.dashboard.TEACHER_SCALARS
            row = [float(f_remote[2]), float(np.sqrt(f_h @ f_h))]
            row += [delay_ms(delay), float(self.link.gaps)]
            log.scalars(t, None, [*row, self.tdpa.port.observed_j])
        if log.due_spatial(k):
            hand = op.x_hand if op.hands_on else None
            log.arm(t, None, self.robot.dyn.skeleton(), x, f_remote, q=self.robot.q, hand=hand)

    def delay_damper(self, f_render: np.ndarray) -> float:
        """The delay damping (N s/m) along the table's normal (z, the direction the delayed
        contact stiffness acts in), faded in over the first 2 N of rendered normal force. Not
        along the rendered force itself: its friction part would make the damper push
        steadily against the motion's direction. The handle stays free across the table."""
        d = self.delay_damping
        if d == 0.0:
            return 0.0
        return d * min(abs(float(f_render[2])) / CONTACT_FADE_N, 1.0)

    def coast(self, n: int, braked: int = 0) -> None:
        """``n`` ticks missed under the last torque, then ``braked`` with the arm braked."""
        self.robot.coast(n, braked)  # braked: the hand's force off (Robot.coast)
        n += braked
        self.k += n
        self._coasted += n

    def _message(self, seq: int, t: float) -> TeacherState:
        port = self.tdpa.port
        return TeacherState(
            seq,
            t,
            self.robot.x,
            self.robot.xd,
            self.f_h,
            port.e_in,
            port.e_out,
            self.tdpa.e_in_force,
        )

    def report(self) -> dict:
        return {
            "role": self.role,
            "sim_s": self.sim_time(),
            "scenario_t0_s": self.scenario_t0,
            "scenario_t0_clock": self.scenario_t0_clock,
            "network": self.link.stats(),
            "bounds": self.divergence.summary(),
            "safety": {**self.safety.summary(), "releases": self.release.releases},
            "tdpa": {
                "enabled": self.cfg.tdpa.enabled,
                "delay_damping_ns_m": self.delay_damping,
                **self.tdpa.state(),
            },
            "sections_us": self.timer.summary_us(),
        }

    def close(self) -> None:
        self.link.transport.close()
