"""The student station: the student robot (SR) on its table, following the teacher and, as η
rises, its own reference (P1 (3)-(8)); its contact force estimated from joint torques.

Safe state: while the teacher is absent (never seen, or gone for longer than the link timeout),
the SR holds the pose it had when the teacher was lost, compliantly and with no force
feed-forward. When the teacher is back, the coupling ramps in again without any restart.
"""

from __future__ import annotations

import numpy as np

from common.loop import SectionTimer
from common.messages import StudentState, TeacherState
from common.robot import Robot
from common.station_base import Divergence, PeerLink, StationClock, rms
from common.trace import Trace
from common.transport import Transport
from student_station.config import StudentConfig
from student_station.controller import blend, hold_force, impedance_force, teleop_force
from student_station.learning import LearnerReference
from student_station.reference import (
    AutonomySource,
    FixedAutonomy,
    HoldReference,
    Reference,
    ReferenceSource,
)

SECTIONS = ("physics", "dynamics", "control", "messaging", "logging")
PHYSICS, DYNAMICS, CONTROL, MESSAGING, LOGGING = range(len(SECTIONS))
RECOVERY_S = 0.05  # after a stall or stale data, ticks count as disturbed for this long
TEACHER_IDLE = TeacherState(0, 0.0, np.zeros(3), np.zeros(3), np.zeros(3))


class StudentStation(StationClock):
    role = "student"

    def __init__(
        self,
        cfg: StudentConfig,
        transport: Transport,
        reference: ReferenceSource | None = None,
        autonomy: AutonomySource | None = None,
        trace_capacity: int = 360_000,
    ) -> None:
        self.cfg = cfg
        self.robot = Robot(cfg.panda, cfg.scene, cfg.posture, cfg.start_xyz)
        self.dt = self.robot.dt
        self.k = 0  # ticks and coasted steps so far
        self.clock_origin = 0.0  # see clock()
        self.timer = SectionTimer(SECTIONS)
        self.link = PeerLink(self.role, transport, cfg.link, cfg.limits, self.clock)
        if reference is None:
            reference = LearnerReference(cfg.learner, self.dt) if cfg.learn else HoldReference()
        self.reference = reference
        self.autonomy = autonomy if autonomy is not None else FixedAutonomy(cfg.eta)
        self.rng = np.random.default_rng(cfg.sensing.seed)
        self.x_hold = self.robot.x.copy()
        self.divergence = Divergence(np.array(cfg.start_xyz))
        self.f_ext = np.zeros(3)
        self.eta = float(cfg.eta)
        self._ref = self._hold_reference()
        self.bad_references = 0  # ticks whose reference was not finite (replaced by a hold)
        self._sq = np.zeros(2)  # teleoperation tracking: Σ xy error², Σ force error²
        self._n_sq = 0
        self._sq_all = np.zeros(2)  # the same over every tick, disturbed or not
        self._n_all = 0
        self._disturbed_at = float("-inf")  # clock time of the last stall or stale data
        every = max(1, round(1.0 / (cfg.trace_hz * self.dt)))
        self.trace = Trace(
            {
                "t": 1,
                "t_clock": 1,
                "x": 3,
                "x_t": 3,
                "f_ext": 3,
                "f_h": 3,
                "present": 1,
                "coupling": 1,
                "eta": 1,
                "omega": 1,
                "x_ref": 3,
                "f_ref": 3,
            },
            every,
            trace_capacity,
        )

    # -- one control tick -------------------------------------------------------------------
    def tick(self) -> None:
        robot, link, timer = self.robot, self.link, self.timer
        timer.start()
        robot.sense()
        self.f_ext = robot.contact_force() + self.rng.normal(0.0, self.cfg.sensing.force_noise_n, 3)
        timer.lap(DYNAMICS)
        event = link.poll()
        timer.lap(MESSAGING)
        if event == "lost" or (event is None and not link.present and self.k == 0):
            self.x_hold = robot.x.copy()
        teacher = link.last if link.present else TEACHER_IDLE
        x, xd = robot.x, robot.xd
        # nothing is demonstrated while the teacher is away: learning is frozen (η = 1 for it)
        ref = self.reference.step(x, xd, self.f_ext, self.eta if link.present else 1.0, self.dt)
        if not all(np.isfinite(v).all() for v in ref):  # never let it reach the controller
            self.bad_references += 1
            ref = self._hold_reference()
        self._ref = ref
        w = link.coupling()
        if w > 0.0:
            x_t = link.held_position(teacher)
            u_t = teleop_force(
                x_t, link.held(teacher, "xd"), link.held(teacher, "f_h"), x, xd, self.cfg.teleop
            )
            self.eta = self.autonomy.step(teacher.f_h, ref, x, self.f_ext, self.dt)
            Lambda = robot.dyn.Lambda
            u_ufic = impedance_force(
                ref.x_ref,
                ref.xd_ref,
                ref.xdd_ref,
                ref.f_ref,
                x,
                xd,
                Lambda,
                -Lambda @ robot.dyn.dJdq[:3],
                self.cfg.impedance,
            )
            u = blend(self.eta, u_ufic, u_t)
            if w < 1.0:  # ramping in: blend from the safe hold
                u = u + (1.0 - w) * (hold_force(self.x_hold, x, xd, self.cfg.hold) - u)
            if self.clock() - link.coupled_since >= self.cfg.metrics_settle_s:
                self._accumulate(teacher)
        else:
            u = hold_force(self.x_hold, x, xd, self.cfg.hold)
        robot.command(u)
        timer.lap(CONTROL)
        link.publish(self._message)
        timer.lap(MESSAGING)
        self.divergence.check(x, self.f_ext)
        if self.trace.due():
            self.trace.record(
                t=self.sim_time(),
                t_clock=self.clock(),
                x=x,
                x_t=teacher.x,
                f_ext=self.f_ext,
                f_h=teacher.f_h,
                present=float(link.present),
                coupling=w,
                eta=self.eta,
                omega=ref.omega,
                x_ref=ref.x_ref,
                f_ref=ref.f_ref,
            )
        timer.lap(LOGGING)
        robot.step()
        timer.lap(PHYSICS)
        timer.end()
        self.k += 1

    def _hold_reference(self) -> Reference:
        zero = np.zeros(3)
        return Reference(self.robot.x.copy(), zero, zero, zero, 0.0)

    def coast(self, n: int) -> None:
        self.robot.coast(n)
        self.k += n
        self._disturbed_at = self.clock()

    def _message(self, seq: int, t: float) -> StudentState:
        r = self.robot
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
        )

    def _accumulate(self, teacher: TeacherState) -> None:
        """Same-instant tracking error: the teacher's position is carried forward from its stamp
        to now with its own velocity, so the figure does not depend on how old the last message
        happens to be (one tick in lockstep, a fraction of a ms over Zenoh).

        Undisturbed ticks and all ticks are summed apart. A tick is disturbed when the teacher's
        data is older than the first-order hold, or was within the last ``RECOVERY_S``, or this
        station coasted through a stall then (the VM freezes processes for tens of ms at times):
        those show in the all-ticks figures and the disturbed fraction, not in the controller's
        own tracking figure."""
        now = self.clock()
        age = max(now - teacher.t, 0.0)
        if age > 1e-3 * self.cfg.link.foh_max_ms:
            self._disturbed_at = now
        e_xy = self.robot.x[:2] - (teacher.x[:2] + age * teacher.xd[:2])
        e_f = self.f_ext[2] - teacher.f_h[2]
        sq = np.array([e_xy @ e_xy, e_f * e_f])
        self._sq_all += sq
        self._n_all += 1
        if now - self._disturbed_at > RECOVERY_S:
            self._sq += sq
            self._n_sq += 1

    # -- reporting ------------------------------------------------------------------------
    def report(self) -> dict:
        """This station's figures: network (SPEC §6) and teleoperation tracking."""
        return {
            "role": self.role,
            "sim_s": self.sim_time(),
            "network": self.link.stats(),
            "bounds": self.divergence.summary(),
            "bad_references": self.bad_references,
            "sections_us": self.timer.summary_us(),
            "teleop": {
                "xy_rmse_m": rms(self._sq[0], self._n_sq),
                "force_rmse_n": rms(self._sq[1], self._n_sq),
                "samples": self._n_sq,
                "xy_rmse_all_m": rms(self._sq_all[0], self._n_all),
                "force_rmse_all_n": rms(self._sq_all[1], self._n_all),
                "disturbed_fraction": 1.0 - self._n_sq / self._n_all if self._n_all else None,
            },
        }

    def close(self) -> None:
        self.link.transport.close()
