"""The scripted human operator of the dough-rolling experiment (P2 §IV), holding the teacher
robot's handle.

The hand is a spring-damper (the scenario's ``[operator]`` stiffness and damping) pulling the
handle towards a hand target, plus the forces the phase asks of it. Per phase kind:

- teleoperation (P2 (4)-(5), Fig. 6): the hand takes the handle to the first stroke's start,
  lowers it at ``approach_speed`` until it feels the dough, ramps its press in, draws the
  minimum-jerk strokes along y (x held at the dough's centre) while pressing with ``fz`` over
  the stroke's phase, then ramps the press out and lifts by ``hover``;
- force teleoperation (Fig. 7): the handle is held in x-y; while the student's pin is on the
  dough the hand presses along z with ``fz`` over the stroke phase the student reports (the
  student presses with the hand's z force);
- autonomous: the hand lets go over ``release_s``;
- shared (Fig. 9): the hand holds the handle and feels the rendered force, low-passed at
  ``perception_hz`` and delayed by ``reaction_s``. The first time the felt |f_y| exceeds
  ``start_fy`` it presses the button (γ = 1) and moves its target height at
  gain·(|f̃_y| − fy_target) (clipped to ±max_rate and to ``lift``): lifting is pressing less,
  through the device output u_z = device_gain·(z − z_grasp). The button is released after the
  last stroke.

Pure: time, the handle's state, the felt force and the student's progress in; the hand's force,
γ and u out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from common.rolling_spec import Control, PhaseSpec, RollingOperatorSpec, StrokeSpec
from common.scenario import FourierAxis
from common.strokes import min_jerk, stroke_at
from teacher_station.rolling.haptic import DeviceOutput


@dataclass(frozen=True)
class RollingOperatorConfig:
    """How the scripted hand moves, beyond what the scenario says."""

    reach_s: float = 1.0  # s, teleoperation: to the first stroke's start (minimum jerk)
    contact_n: float = 1.0  # N, teleoperation: felt upward z force that tells it "on the dough"
    search_m: float = 0.1  # m, teleoperation: it lowers at most this far looking for the dough
    press_s: float = 0.3  # s, its press ramps in (and out) over this (C1 smoothstep)
    release_s: float = 0.2  # s, autonomous: its grip fades over this
    # While it presses with a force the hand gives way with the handle, but not beyond its
    # reach: past reach_m of vertical travel from where the press began it stiffens.
    reach_m: float = 0.1
    reach_stiffness: float = 1000.0  # N/m
    # The student's stages with the pin on the dough (TRANSITION_IN, ROLL, TRANSITION_OUT of
    # student_station.rolling.controller.Stage), and its ROLL stage: the metrics' time base.
    contact_stages: tuple[int, ...] = (2, 3, 4)
    roll_stage: int = 3
    perception_sample_s: float = 0.001  # s, the felt force's delay line is sampled at this

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("reach_s", 0.0, 10.0),
            ("contact_n", 0.05, 50.0),
            ("search_m", 0.001, 0.5),
            ("press_s", 0.0, 5.0),
            ("release_s", 0.0, 5.0),
            ("reach_m", 0.001, 1.0),
            ("reach_stiffness", 0.0, 1e5),
            ("perception_sample_s", 1e-4, 0.01),
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{name} must be in [{lo}, {hi}], got {value!r}")
        stages = self.contact_stages
        if not (stages and all(isinstance(s, int) and s >= 0 for s in stages)):
            raise ValueError(f"contact_stages must be stage numbers >= 0, got {stages!r}")
        if self.roll_stage not in stages:
            raise ValueError(
                f"roll_stage must be one of contact_stages {stages}, got {self.roll_stage!r}"
            )


class TeleopStage(IntEnum):
    """The hand's own progress in a teleoperation phase."""

    REACH = 0
    LOWER = 1
    PRESS = 2
    STROKE = 3
    LIFT = 4
    DONE = 5


class OperatorAction(NamedTuple):
    """One tick of the hand (``f_h`` and ``u`` are the operator's buffers: copy to keep)."""

    f_h: np.ndarray  # (3,) N, the hand's force on the handle, base frame
    gamma: int  # the correction button, P2 (11): 1 while correcting
    u: np.ndarray  # (3,) N, the device output (zero unless γ = 1)


def _series(axis: FourierAxis | None):
    """fz(phase), N, of a Fourier series over the stroke's phase ∈ [0, 1) (θ = 2π·phase)."""
    if axis is None:
        return lambda phase: 0.0
    terms = tuple(
        (float(k + 1), float(a), float(b))
        for k, (a, b) in enumerate(zip(*axis.padded(axis.harmonics), strict=True))
    )
    mean = float(axis.mean)

    def fz(phase: float) -> float:
        th, v = 2.0 * math.pi * phase, mean
        for k, a, b in terms:
            v += a * math.cos(k * th) + b * math.sin(k * th)
        return v

    return fz


def smoothstep(s: float) -> float:
    """3s² − 2s³ on s clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class RollingOperator:
    """The scripted hand for one phase: ``start`` it when the phase begins, then ``step`` it
    every tick."""

    def __init__(
        self,
        spec: RollingOperatorSpec,
        stroke: StrokeSpec,
        phase: PhaseSpec,
        center: tuple[float, float],
        cfg: RollingOperatorConfig | None = None,
    ) -> None:
        hand = (Control.TELEOPERATION, Control.FORCE_TELEOPERATION)
        if phase.control in hand and phase.fz is None:
            raise ValueError(f"phase {phase.name!r}: fz must be given for {phase.control.value}")
        if phase.control == Control.SHARED and phase.correct is None:
            raise ValueError(f"phase {phase.name!r}: correct must be given for shared control")
        self.cfg = cfg if cfg is not None else RollingOperatorConfig()
        self.spec, self.stroke, self.phase = spec, stroke, phase
        self.center = (float(center[0]), float(center[1]))
        self.k, self.d = float(spec.stiffness), float(spec.damping)
        self._fz = _series(phase.fz)
        n_delay = round(spec.reaction_s / self.cfg.perception_sample_s)
        self._n_delay = n_delay
        # The delay line of the low-passed felt force: per axis a ring of samples (Python
        # lists: a sample's write and read cost tens of ns, where numpy's cost a µs).
        self._ring = [[0.0] * (n_delay + 2) for _ in range(3)]
        self._f_h, self._u = np.zeros(3), np.zeros(3)
        self._effort = [0.0] * phase.strokes  # ∫|u| dt per stroke, N s
        self._stroke_s = [0.0] * phase.strokes  # ROLL time per stroke, s
        self.device: DeviceOutput | None = None
        self._started = False

    def start(self, t: float, x_handle: np.ndarray) -> None:
        """Begin the phase at ``t`` (s): the hand grasps the handle at ``x_handle`` (3,), m."""
        self.grasp = tuple(float(v) for v in x_handle[:3])
        self.t0 = t
        self._f_h[:] = 0.0
        self._u[:] = 0.0
        self.teleop_stage = TeleopStage.REACH
        self._t_stage = self._t_up = t
        self._z_target = self.grasp[2]  # m, the hand's height target (spring mode)
        self._z_press = self.grasp[2]  # m, where the current press began (its reach)
        self._y_end = self.center[1] - self.stroke.amplitude
        self._t_stroke0 = math.inf
        self.weight = 0.0  # the share of the hand's z that is a press (force) over a hold
        self._w_from, self._w_to, self._t_w = 0.0, 0.0, t
        self.gamma = 0
        self.t_gamma: float | None = None  # when the button went down
        self.released = False  # the button was released: no further correction
        self._rolled = False
        self.lift_m = 0.0  # the hand's height target above its grasp height, shared control
        self.lift_rate = 0.0  # m/s
        self.felt_lp = [0.0, 0.0, 0.0]  # the low-passed felt force, N
        for axis in self._ring:
            axis[:] = [0.0] * len(axis)
        self._head, self._t_sample = 0, t
        self._alpha_dt, self._alpha = -1.0, 0.0
        self._effort[:] = [0.0] * len(self._effort)
        self._stroke_s[:] = [0.0] * len(self._stroke_s)
        self._u_abs = 0.0  # |u|, N
        self._roll_s = self._gamma_s = 0.0
        c = self.phase.correct
        if c is not None:
            self.device = DeviceOutput(self.grasp, float(c.device_gain))
        self._started = True

    def step(self, t, dt, x_m, xd_m, felt_n, student) -> OperatorAction:
        """The hand at ``t`` (s), ``dt`` (s) after the last tick, with the handle at ``x_m`` (3,),
        m, moving at ``xd_m`` (3,), m/s, feeling ``felt_n`` (3,), N (the rendered force), and
        the student at ``student`` = (stage, stroke index, stroke phase ∈ [0, 1))."""
        if not self._started:
            raise RuntimeError("start() the operator at the phase's beginning before step()")
        stage, stroke, phase = student
        x_m, xd_m, felt_n = x_m.tolist(), xd_m.tolist(), felt_n.tolist()  # floats: cheaper
        self._perceive(t, dt, felt_n)
        if self._u_abs != 0.0:
            self._u[:] = 0.0
            self._u_abs = 0.0
        control = self.phase.control
        if control == Control.TELEOPERATION:
            self._teleop(t, x_m, xd_m, felt_n)
        elif control == Control.FORCE_TELEOPERATION:
            self._press_on_dough(t, x_m, xd_m, stage in self.cfg.contact_stages, phase)
        elif control == Control.AUTONOMOUS:
            self._let_go(t, x_m, xd_m)
        else:
            self._correct(t, dt, x_m, xd_m, stage, stroke)
        self._account(dt, stage, stroke)
        return OperatorAction(self._f_h, self.gamma, self._u)

    @property
    def perceived(self) -> np.ndarray:
        """f̃ (3,), N: the felt force, low-passed and ``reaction_s`` old (a copy)."""
        i = (self._head - self._n_delay) % len(self._ring[0])
        return np.array([axis[i] for axis in self._ring])

    def effort_per_stroke(self) -> tuple[float, ...]:
        """Mean |u| (N) over the student's ROLL time in each stroke, for the strokes rolled."""
        return tuple(
            float(e / s) for e, s in zip(self._effort, self._stroke_s, strict=True) if s > 0.0
        )

    def gamma_fraction(self) -> float:
        """The share of the student's ROLL time with the button down (0 if it never rolled)."""
        return self._gamma_s / self._roll_s if self._roll_s > 0.0 else 0.0

    # -- the hand --------------------------------------------------------------------------

    def _hold_xy(self, tx, ty, txd, tyd, x_m, xd_m) -> None:
        """The hand's spring-damper towards (tx, ty) moving at (txd, tyd), into f_h[0:2]."""
        k, d, f = self.k, self.d, self._f_h
        f[0] = k * (tx - x_m[0]) + d * (txd - xd_m[0])
        f[1] = k * (ty - x_m[1]) + d * (tyd - xd_m[1])

    def _z_force(self, t, z, zd, fz) -> float:
        """The hand's z force: a spring towards its height target blended with a press ``fz``
        (its damping on the handle kept), stiffened beyond its reach while pressing."""
        w = self._weight(t)
        spring = self.k * (self._z_target - z)
        f = (1.0 - w) * spring + w * fz - self.d * zd
        travel = z - self._z_press
        if w > 0.0 and abs(travel) > self.cfg.reach_m:
            f -= self.cfg.reach_stiffness * (travel - math.copysign(self.cfg.reach_m, travel))
        return f

    def _weight(self, t: float) -> float:
        """The press weight, ramping from w_from to w_to over press_s from t_w."""
        s = (t - self._t_w) / self.cfg.press_s if self.cfg.press_s > 0.0 else 1.0
        self.weight = self._w_from + (self._w_to - self._w_from) * smoothstep(s)
        return self.weight

    def _ramp(self, t: float, to: float, z: float) -> None:
        """Start ramping the press weight to ``to`` from its value now; a hold grips at ``z``."""
        self._w_from, self._w_to, self._t_w = self.weight, to, t
        if to > 0.0:
            self._z_press = z
        else:
            self._z_target = z

    # -- the phase kinds -------------------------------------------------------------------

    def _teleop(self, t, x_m, xd_m, felt_n) -> None:
        st, cfg, sk = self.teleop_stage, self.cfg, self.stroke
        (cx, cy), (gx, gy, gz) = self.center, self.grasp
        y0, z = cy - sk.amplitude, x_m[2]
        tx, ty, txd, tyd, fz = cx, y0, 0.0, 0.0, self._fz(0.0)
        if st == TeleopStage.REACH:
            s = (t - self._t_stage) / cfg.reach_s if cfg.reach_s > 0.0 else 1.0
            b, bd, _ = min_jerk(s)
            rate = bd / cfg.reach_s if 0.0 < s < 1.0 else 0.0
            tx, ty = gx + (cx - gx) * b, gy + (y0 - gy) * b
            txd, tyd = (cx - gx) * rate, (y0 - gy) * rate
            if s >= 1.0:
                self._enter(TeleopStage.LOWER, t)
        elif st == TeleopStage.LOWER:
            self._z_target = max(gz - sk.approach_speed * (t - self._t_stage), gz - cfg.search_m)
            if felt_n[2] > cfg.contact_n:
                self._ramp(t, 1.0, z)
                self._enter(TeleopStage.PRESS, t)
        elif st == TeleopStage.PRESS:
            if t - self._t_stage >= cfg.press_s:
                self._t_stroke0 = t
                self._enter(TeleopStage.STROKE, t)
        if self.teleop_stage == TeleopStage.STROKE:
            p = stroke_at(t - self._t_stroke0, cy, sk.amplitude, sk.duration, self.phase.strokes)
            ty, tyd, fz, self._y_end = p.y, p.yd, self._fz(p.phase), p.y
            if p.index >= self.phase.strokes:
                self._ramp(t, 0.0, z)
                self._enter(TeleopStage.LIFT, t)
        if self.teleop_stage >= TeleopStage.LIFT:
            ty = self._y_end
            top = self._z_press + sk.hover
            self._z_target = min(self._z_target + sk.approach_speed * max(t - self._t_up, 0.0), top)
            self._t_up = t
            if self._z_target >= top and self.weight <= 0.0:
                self.teleop_stage = TeleopStage.DONE
        self._hold_xy(tx, ty, txd, tyd, x_m, xd_m)
        self._f_h[2] = self._z_force(t, z, xd_m[2], fz)

    def _enter(self, stage: TeleopStage, t: float) -> None:
        self.teleop_stage, self._t_stage, self._t_up = stage, t, t

    def _press_on_dough(self, t, x_m, xd_m, on_dough: bool, phase: float) -> None:
        """Force teleoperation: hold x-y at the grasp point; press with fz(phase) on the dough."""
        z = x_m[2]
        if on_dough and self._w_to == 0.0:
            self._ramp(t, 1.0, z)
        elif not on_dough and self._w_to == 1.0:
            self._ramp(t, 0.0, z)
        self._hold_xy(self.grasp[0], self.grasp[1], 0.0, 0.0, x_m, xd_m)
        self._f_h[2] = self._z_force(t, z, xd_m[2], self._fz(phase))

    def _let_go(self, t, x_m, xd_m) -> None:
        """Autonomous: the grip on the grasp point fades to nothing over release_s."""
        s = (t - self.t0) / self.cfg.release_s if self.cfg.release_s > 0.0 else 1.0
        grip = 1.0 - smoothstep(s)
        if grip <= 0.0:
            self._f_h[:] = 0.0
            return
        k, d, g = self.k, self.d, self.grasp
        for i in range(3):
            self._f_h[i] = grip * (k * (g[i] - x_m[i]) - d * xd_m[i])

    def _correct(self, t, dt, x_m, xd_m, stage, stroke) -> None:
        """Shared control: the button and the hand's height from the felt |f_y| (P2 Fig. 9)."""
        c, lo_hi = self.phase.correct, self.phase.correct.lift
        fy = abs(self._ring[1][(self._head - self._n_delay) % len(self._ring[1])])
        on_dough = stage in self.cfg.contact_stages
        self._rolled = self._rolled or on_dough
        if self.gamma == 0 and not self.released and fy > c.start_fy:
            self.gamma, self.t_gamma = 1, t
        if self.gamma == 1 and (stroke >= self.phase.strokes or (self._rolled and not on_dough)):
            self.gamma, self.released = 0, True
        if self.gamma == 1:
            excess = fy - c.fy_target
            rate = c.gain * excess * (1.0 if excess > 0.0 else c.relax)
            rate = min(max(rate, -c.max_rate), c.max_rate)
        else:  # back to the grasp height once released
            rate = min(max(-self.lift_m / max(dt, 1e-9), -c.max_rate), c.max_rate)
        if (self.lift_m >= lo_hi[1] and rate > 0.0) or (self.lift_m <= lo_hi[0] and rate < 0.0):
            rate = 0.0
        self.lift_m = min(max(self.lift_m + rate * dt, lo_hi[0]), lo_hi[1])
        self.lift_rate = rate
        g = self.grasp
        self._hold_xy(g[0], g[1], 0.0, 0.0, x_m, xd_m)
        # The grip holds its height against the push it feels (the low-passed felt z force,
        # without the deliberate reaction's delay: a reflex), so the handle's height is the
        # hand's target and u_z what the hand means.
        z, zd = x_m[2], xd_m[2]
        self._f_h[2] = self.k * (g[2] + self.lift_m - z) + self.d * (rate - zd) - self.felt_lp[2]
        if self.gamma == 1:
            ux, uy, uz = self.device.u(x_m, self._u).tolist()
            self._u_abs = math.sqrt(ux * ux + uy * uy + uz * uz)

    # -- perception and metrics ------------------------------------------------------------

    def _perceive(self, t: float, dt: float, felt_n) -> None:
        """Low-pass the felt force at perception_hz into felt_lp and sample it into the delay
        line every perception_sample_s."""
        if dt > 0.0:
            if dt != self._alpha_dt:
                self._alpha_dt = dt
                self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.spec.perception_hz * dt)
            a, lp = self._alpha, self.felt_lp
            for j in range(3):
                lp[j] += a * (felt_n[j] - lp[j])
        (rx, ry, rz), lp = self._ring, self.felt_lp
        n, period = len(rx), self.cfg.perception_sample_s
        if t - self._t_sample > n * period:  # after a gap: the line holds the present
            for axis, v in zip(self._ring, lp, strict=True):
                axis[:] = [v] * n
            self._t_sample = t
        while t >= self._t_sample - 1e-9:
            h = self._head = (self._head + 1) % n
            rx[h], ry[h], rz[h] = lp
            self._t_sample += period

    def _account(self, dt: float, stage: int, stroke: int) -> None:
        if stage != self.cfg.roll_stage or not 0 <= stroke < self.phase.strokes:
            return
        self._roll_s += dt
        self._gamma_s += dt * self.gamma
        self._stroke_s[stroke] += dt
        self._effort[stroke] += dt * self._u_abs
