"""The student station: the student robot (SR) on its table, following the teacher and, as η
rises, its own learned reference (P1 (3)-(8)); its contact force estimated from joint torques.

Per tick: sense; learn from the SR's own motion and force while η < 1 and play the reference
(P1 (9)-(27)); move η by the autonomy law (P1 (18)-(21)); command
u_s = η (u_m + u_f) + (1 − η) u_t,s with the force part u_f passed through the energy tank.

Safe state: while the teacher is absent (never seen, or gone for longer than the link timeout),
the SR holds the pose it had when the teacher was lost, compliantly and with no force
feed-forward. When the teacher is back, the coupling ramps in again without any restart.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from common.dashboard import delay_ms
from common.loop import SectionTimer
from common.messages import StudentState, TeacherState
from common.passivity import StudentPassivity
from common.robot import Robot, SensorNoise
from common.safety import Safety, log_crossings, tool_limited
from common.station_base import Divergence, PeerLink, StationClock
from common.task_control import InertiaShaper, hold_force, inertial_wrench
from common.trace import Trace
from common.transport import Transport
from netem.model import Impairment
from student_station.autonomy import AutonomyLaw
from student_station.config import StudentConfig
from student_station.controller import command, finite, gains_vector
from student_station.force_control import ForcePID
from student_station.learner import Skill
from student_station.learning import LearnerReference
from student_station.reference import (
    AutonomySource,
    FixedAutonomy,
    HoldReference,
    Reference,
    ReferenceSource,
)
from student_station.tank import EnergyTank
from student_station.telemetry import TRACE_COLUMNS, record_trace
from student_station.tracking import TeleopTracking

if TYPE_CHECKING:
    from common.dashboard_logger import StationLogger

SECTIONS = ("physics", "dynamics", "control", "messaging", "logging")
PHYSICS, DYNAMICS, CONTROL, MESSAGING, LOGGING = range(len(SECTIONS))
TEACHER_IDLE = TeacherState(0, 0.0, np.zeros(3), np.zeros(3), np.zeros(3))
AUTONOMY_HOLD_S = 0.2  # η may not rise for this long after a stall (its errors are the stall's)
LEARN_HOLD_S = 0.2  # learning waits this long after the demonstration was disturbed
# a gap this long between the stamps of two consecutive teacher states is a stall of the teacher
# (its braked arm catches up with the hand afterwards), not a loss: 20 messages in a row
TEACHER_STALL_S = 0.02
ETA_AUTONOMOUS = 0.99  # η at which a skill counts as learned and is saved
# η must fall below this (the human has taken the lead back: a new demonstration) before the
# next save; a dip that bounces back to 1 (seen at 0.5-0.7 when the operator's first push of a
# new skill eases off) would save the old skill again under the new one's name
ETA_REARM = 0.1


ZERO3 = np.zeros(3)


def _default_reference(cfg: StudentConfig, dt: float, skill: Skill | None) -> ReferenceSource:
    """The learner when learning or given a saved ``skill`` (started from it), else a hold."""
    if cfg.learn or skill is not None:
        return LearnerReference(cfg.learner, dt, skill)
    return HoldReference()


def _default_autonomy(cfg: StudentConfig, skill: Skill | None) -> AutonomySource:
    """The configured fixed η, or else the autonomy law."""
    if cfg.eta is not None:
        return FixedAutonomy(cfg.eta)
    law_cfg = cfg.autonomy
    if skill is not None:  # a saved skill is run autonomously from the start
        law_cfg = dataclasses.replace(law_cfg, eta0=1.0)
    return AutonomyLaw(law_cfg)


class StudentStation(StationClock):
    role = "student"

    def __init__(
        self,
        cfg: StudentConfig,
        transport: Transport,
        reference: ReferenceSource | None = None,
        autonomy: AutonomySource | None = None,
        trace_capacity: int = 360_000,
        skill: Skill | None = None,
        on_autonomous: Callable[[Skill, float], None] | None = None,
        impairment: Impairment | None = None,
        dashboard: StationLogger | None = None,
    ) -> None:
        """``skill``: start from a saved skill, autonomous (η = 1) once the teacher is there.
        ``on_autonomous(skill, t)`` is called with the learned skill each time η reaches 0.99
        (``t``: seconds since the teacher first appeared)."""
        self.cfg = cfg
        self.robot = Robot(cfg.panda, cfg.scene, cfg.posture, cfg.start_xyz)
        self.dt = self.robot.dt
        self.k = 0  # ticks and coasted steps so far
        self.clock_origin = 0.0  # see clock()
        self.timer = SectionTimer(SECTIONS)
        self.link = PeerLink(
            self.role, transport, cfg.link, cfg.limits, self.clock, impairment, predicts=True
        )
        self.reference = _default_reference(cfg, self.dt, skill) if reference is None else reference
        self.autonomy = _default_autonomy(cfg, skill) if autonomy is None else autonomy
        self.force_pid = ForcePID(cfg.force)
        self._gains = gains_vector(cfg.teleop, cfg.impedance, cfg.hold)
        self.tank = EnergyTank(cfg.tank)
        self.tank_scale = 1.0
        self.tdpa = StudentPassivity(cfg.tdpa)
        self.dashboard = dashboard  # Rerun logging (common.dashboard_logger), decimated and batched
        self._cycle: list[np.ndarray] = []  # the reference's x-y over the current period
        self._cycle_phase = 0.0
        self._cycle_t = 0.0
        self._moment: np.ndarray | None = None  # feed-forward moment of the reference
        self._coasted = 0  # ticks coasted through since the last tick
        self._stalled_at = float("-inf")  # clock time of the last stall coasted through
        self._disturbed_at = float("-inf")  # clock time the demonstration was last disturbed
        self.shaper = InertiaShaper(cfg.shaping, self.dt, self.robot.xd)
        self._shaping = np.zeros(3)
        self.on_autonomous = on_autonomous
        self._armed = skill is None  # a started-from skill is not saved again
        self.skills_saved = 0
        self.t_first_seen: float | None = None  # clock time the teacher first appeared
        self.rng = np.random.default_rng(cfg.sensing.seed)
        self.noise = SensorNoise(cfg.sensing.force_noise_n, self.rng)
        self.x_hold = self.robot.x.copy()
        self.divergence = Divergence(np.array(cfg.start_xyz))
        self.safety = self._tool_safety()
        self.f_ext = np.zeros(3)
        self.eta = float(getattr(self.autonomy, "eta", 0.0))
        self._ref = self._hold_reference()
        self.bad_references = 0  # ticks whose reference was not finite (replaced by a hold)
        self.tracking = TeleopTracking(1e-3 * cfg.link.foh_max_ms)
        every = max(1, round(1.0 / (cfg.trace_hz * self.dt)))
        self.trace = Trace(TRACE_COLUMNS, every, trace_capacity)

    def _tool_safety(self) -> Safety:
        """The safety layer, its force limit kept below what the tool (the sponge) can take."""
        cfg = self.cfg
        scene = cfg.scene  # the sponge bottoms out at its spring times its travel
        capacity = scene.sponge_stiffness_n_m * scene.sponge_travel_m if scene.table else None
        safety_cfg = tool_limited(cfg.safety, capacity)
        return Safety(safety_cfg, cfg.start_xyz, *self.robot.dyn.joint_limits)

    # -- one control tick -------------------------------------------------------------------
    def tick(self) -> None:
        robot, link, timer = self.robot, self.link, self.timer
        timer.start()
        robot.sense()
        self.f_ext = robot.contact_force(self.noise.sample())
        timer.lap(DYNAMICS)
        event = link.poll()
        timer.lap(MESSAGING)
        self._on_link_event(event)
        teacher = link.last if link.present else TEACHER_IDLE
        x, xd = robot.x, robot.xd
        span = self._step_shaping(xd)
        w = link.coupling()
        ref = self._step_reference(x, xd, span, w)
        u = self._control_force(teacher, ref, w, x, xd)
        self._command_safely(u, x, xd)
        timer.lap(CONTROL)
        link.publish(self._message)
        timer.lap(MESSAGING)
        self.divergence.check(x, self.f_ext)
        if self.trace.due():
            record_trace(self, teacher, ref, w, x)
        if self.dashboard is not None:
            self._log_dashboard(self.dashboard, ref, x)
        timer.lap(LOGGING)
        robot.step()
        timer.lap(PHYSICS)
        timer.end()
        self.k += 1

    def _on_link_event(self, event: str | None) -> None:
        """Hold the pose where the teacher is lost (or never seen); restart the TDPA when back."""
        link = self.link
        if event == "lost" or (event is None and not link.present and self.k == 0):
            self.x_hold = self.robot.x.copy()
            self.tdpa.reset_drift()
        elif event == "present":  # observe the channel's energy from the peer's first message
            self.tdpa.restart(link.last.e_in, link.last.e_in_f)

    def _step_shaping(self, xd: np.ndarray) -> float:
        """The inertia shaper's force over this tick; returns the tick's span (s)."""
        # every tick, so its filter stays current (over the ticks coasted through, if any)
        span = (1 + self._coasted) * self.dt
        self._coasted = 0
        self._shaping = self.shaper.step(self.robot.dyn, xd, span)
        return span

    def _step_reference(self, x: np.ndarray, xd: np.ndarray, span: float, w: float) -> Reference:
        """The reference for this tick (learning from a demonstration), a hold if not finite;
        ``w``: the coupling's weight this tick."""
        demonstrating = self._demonstrating(w)
        ref = self.reference.step(x, xd, self.f_ext, self.eta if demonstrating else 1.0, span)
        if not finite(ref.x_ref, ref.xd_ref, ref.xdd_ref, ref.f_ref, ref.omega):
            # never let it reach the controller
            self.bad_references += 1
            ref = self._hold_reference()
        self._ref = ref
        return ref

    def _demonstrating(self, w: float) -> bool:
        """Whether the arm's motion is the teacher's demonstration, to learn from. Not while the
        teacher is away, while the coupling ramps in (``w`` < 1: the arm is partly held), while
        the safety layer holds the arm, nor for ``LEARN_HOLD_S`` after any of these or a stall
        (the braked arms catch up with the hand meanwhile). Learning is frozen then (η = 1 for
        it); the learner's phase runs on, as the hand's does."""
        link, now = self.link, self.clock()
        if not (link.present and w >= 1.0 and self.safety.weight == 0.0):
            self._disturbed_at = now
        elif link.previous is not None and link.last.t - link.previous.t > TEACHER_STALL_S:
            self._disturbed_at = now  # the teacher stalled: nothing stamped between the two
        return now - max(self._disturbed_at, self._stalled_at) > LEARN_HOLD_S

    def _control_force(
        self, teacher: TeacherState, ref: Reference, w: float, x: np.ndarray, xd: np.ndarray
    ) -> np.ndarray:
        """u_s while coupled to the teacher (its tracking measured once settled), else the hold."""
        link = self.link
        if w > 0.0:
            if self.t_first_seen is None:
                self.t_first_seen = link.coupled_since
            u = self._coupled_force(teacher, ref, w)
            if self.clock() - link.coupled_since >= self.cfg.metrics_settle_s:
                self.tracking.add(self.clock(), x, float(self.f_ext[2]), teacher)
            return u
        self.force_pid.reset()
        self._moment = None
        return hold_force(self.x_hold, x, xd, self.cfg.hold)

    def _command_safely(self, u: np.ndarray, x: np.ndarray, xd: np.ndarray) -> None:
        """Command ``u`` and the moment through the safety layer, stepped first."""
        robot, safety = self.robot, self.safety
        crossed = safety.step(
            self.sim_time(), self.dt, x, xd, self.f_ext, robot.q, robot.dq, robot.clamped
        )
        if crossed:
            log_crossings(self.role, crossed, safety, self.sim_time())
        if safety.weight > 0.0 and self._moment is not None:
            self._moment = (1.0 - safety.weight) * self._moment
        robot.command(safety.blend(u, x, xd), self._moment)

    def _log_dashboard(self, log: StationLogger, ref: Reference, x: np.ndarray) -> None:
        """The dashboard's signals at its rates; one x-y strip per period of Ω."""
        k, t = self.k, self.sim_time()
        if log.due_scalar(k):
            nan = float("nan")
            om = [nan, nan, nan]  # an oscillator's ω only while it follows a moving axis
            learner = getattr(self.reference, "learner", None)
            if learner is not None:
                for i in range(3):
                    if learner.active[i]:
                        om[i] = float(learner.omega_bar[i])
            delay = self.link.delay_s
            # in the order of common.dashboard.STUDENT_SCALARS
            row = [*x.tolist(), *ref.x_ref.tolist(), float(self.f_ext[2]), float(ref.f_ref[2])]
            row += [ref.omega, *om, self.eta, delay_ms(delay)]
            row += [float(self.link.gaps), self.tdpa.port.observed_j]
            log.scalars(t, None, row)
            if ref.omega > 0.0:  # the learned DMP's x-y, one strip per cycle (P1 Fig. 4 f-j)
                self._cycle.append(ref.x_ref[:2].copy())
                self._cycle_phase += ref.omega * (t - self._cycle_t)
                if self._cycle_phase >= 2.0 * np.pi and len(self._cycle) > 2:
                    log.dmp_cycle(t, np.array(self._cycle))
                    self._cycle = [self._cycle[-1]]
                    self._cycle_phase -= 2.0 * np.pi
            self._cycle_t = t
        if log.due_spatial(k):
            log.arm(t, None, self.robot.dyn.skeleton(), x, self.f_ext, q=self.robot.q)

    def _coupled_force(self, teacher: TeacherState, ref: Reference, w: float) -> np.ndarray:
        """u_s of P1 (4)-(8) while the teacher is there; blended from the safe hold while the
        coupling ramps in (η is not moved until it has: the state is not yet the controller's)."""
        robot, link, cfg, dt = self.robot, self.link, self.cfg, self.dt
        x, xd = robot.x, robot.xd
        # the teacher's position and velocity (in the table's plane predicted over the link's
        # delay) and the operator's force on the TR, f_d,s
        x_d, xd_d, f_d = link.teleop_target(teacher, cfg.motion_prediction_s)
        # the velocity and force through the passivity controllers (TDPA: the prediction is
        # inside the channel they observe); the admittance controller's drift is carried in
        # the position reference
        weight = w * (1.0 - self.eta)
        drift, xd_d, damping = self.tdpa.step(
            xd_d, f_d, self.f_ext, xd, weight, teacher.e_in, teacher.e_in_f, dt
        )
        # η is held while the coupling ramps in, and may not rise for a moment after this
        # station coasted through a stall (its errors are the stall's); the operator's force
        # still lowers it
        if w >= 1.0:
            stalled = self.clock() - self._stalled_at <= AUTONOMY_HOLD_S
            self.eta = self.autonomy.step(f_d, ref, x, self.f_ext, dt, stalled)
            self._check_autonomous()
        eta = self.eta
        u_f = self.force_pid.step(ref.f_ref, self.f_ext, dt, integrate=eta * self.tank_scale)
        v_err = (ref.xd_ref - xd).tolist()
        dissipated = eta * cfg.impedance.d_n_s_m * (v_err[0] ** 2 + v_err[1] ** 2 + v_err[2] ** 2)
        # P1 (7) through the tank; the mobility Λ⁻¹ = J_v M⁻¹ J_vᵀ prices the tick's own work
        u_f, self.tank_scale = self.tank.step(
            eta * u_f, xd, dissipated, dt, mobility=robot.dyn.Lambda_inv
        )
        ff = inertial_wrench(robot.dyn, ref.xdd_ref)  # M_c ẍ_ref + C_c ẋ_ref of (6)
        # teleoperated, the arm is the same Coriolis-free shaped mass as the teacher's handle
        coriolis = inertial_wrench(robot.dyn, ZERO3)  # −Λ₆ J̇q̇
        u = np.empty(3)
        command(
            eta, w, x_d + drift, xd_d, f_d, damping, ref.x_ref, ref.xd_ref, x, xd, u_f, ff,
            self._shaping + coriolis[:3], self.x_hold, self._gains, u,
        )  # fmt: skip
        self._moment = w * (eta * ff[3:] + (1.0 - eta) * coriolis[3:])
        return u

    def _check_autonomous(self) -> None:
        """Hand the learned skill over each time η reaches autonomy (the skill library)."""
        if self._armed and self.eta >= ETA_AUTONOMOUS:
            self._armed = False
            self.skills_saved += 1
            if self.on_autonomous is not None and isinstance(self.reference, LearnerReference):
                t = self.clock() - (self.t_first_seen or 0.0)
                self.on_autonomous(self.reference.learner.skill(), t)
        elif not self._armed and self.eta < ETA_REARM:
            self._armed = True

    def _hold_reference(self) -> Reference:
        zero = np.zeros(3)
        return Reference(self.robot.x.copy(), zero, zero, zero, 0.0)

    def coast(self, n: int, braked: int = 0) -> None:
        """``n`` ticks missed under the last torque, then ``braked`` with the arm braked."""
        self.robot.coast(n, braked)
        n += braked
        self.k += n
        self._coasted += n
        self._stalled_at = self.clock()
        self.tracking.disturbed(self.clock())

    def _message(self, seq: int, t: float) -> StudentState:
        r, port = self.robot, self.tdpa.port
        return StudentState(
            seq,
            t,
            r.x,
            r.xd,
            self.f_ext,
            self.eta,
            self._ref.x_ref,
            self._ref.f_ref,
            self._ref.omega,
            port.e_in,
            port.e_out,
        )

    # -- reporting ------------------------------------------------------------------------
    def report(self) -> dict:
        """This station's figures: network and teleoperation tracking."""
        return {
            "role": self.role,
            "sim_s": self.sim_time(),
            "network": self.link.stats(),
            "bounds": self.divergence.summary(),
            "safety": self.safety.summary(),
            "bad_references": self.bad_references,
            "autonomy_reached": self.skills_saved,
            "tank": self.tank.state(),
            "tdpa": {"enabled": self.cfg.tdpa.enabled, **self.tdpa.state()},
            "sections_us": self.timer.summary_us(),
            "teleop": self.tracking.summary(),
        }

    def close(self) -> None:
        self.link.transport.close()
