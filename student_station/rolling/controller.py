"""The student's control law for a rolling stroke sequence: approach, roll, retreat (P2 §III).

A stage machine over one phase of work on a piece of dough:

    HOVER → APPROACH → TRANSITION_IN → ROLL → TRANSITION_OUT → RETREAT → DONE

HOVER holds the tool above the first stroke's start; APPROACH lowers it under impedance until
the filtered contact force reaches ``contact_n``; TRANSITION_IN blends the impedance's command
into the hybrid force/position controller's over T (P2 (20)); ROLL is the hybrid controller
(P2 (14)-(19): x-y follow the stroke reference, z presses with f_d); TRANSITION_OUT blends back
to an impedance holding the height where the roll ended, and RETREAT lifts the tool. A pin
stuck in the dough (|f_y| above ``stuck_fy_n`` for ``stuck_s``) ends the roll after
``stuck_retreat_s`` more, so the resistance never grows unbounded.

Pure: sensed force, kinematics and references in, a task force out. The force is filtered by
``ForceKalman`` (P2 §III.C) before anything reads it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from common.task_control import Gains
from student_station.hybrid import HybridConfig, HybridForcePosition
from student_station.kalman import ForceKalman, ForceKalmanConfig
from student_station.transition import ControllerTransition, TransitionConfig


class Stage(IntEnum):
    HOVER = 0
    APPROACH = 1
    TRANSITION_IN = 2
    ROLL = 3
    TRANSITION_OUT = 4
    RETREAT = 5
    DONE = 6


@dataclass(frozen=True)
class RollingControlConfig:
    """The rolling student's control: hybrid law, transitions, filter, stages."""

    hybrid: HybridConfig = field(default_factory=HybridConfig)
    transition: TransitionConfig = field(default_factory=TransitionConfig)
    kalman: ForceKalmanConfig = field(default_factory=ForceKalmanConfig)
    impedance: Gains = field(default_factory=lambda: Gains(2000.0, 100.0))  # off the dough
    hover_s: float = 0.5  # settling above the start before the approach
    # the move to the hover point (minimum jerk, this its peak speed): the next phase's
    # start may be a stroke away, and a stepped impedance target would throw the arm there
    transfer_speed_m_s: float = 0.1
    approach_speed_m_s: float = 0.02  # the impedance target's descent
    contact_n: float = 1.0  # |f_z| (filtered) that ends the approach
    retreat_m: float = 0.04  # lift after the roll
    retreat_speed_m_s: float = 0.04
    stuck_fy_n: float = 6.0  # P2 Fig. 8: beyond this the pin is stuck
    stuck_s: float = 0.1
    stuck_retreat_s: float = 1.0  # a stuck roll is given up after this much more
    # the pressing force a roll may ask (N, magnitudes): a force-controlled pin asked to pull
    # leaves the dough and flies up under its own force loop; one asked for more than the
    # scenario's forces need is a reference gone wrong
    press_min_n: float = 0.5
    press_max_n: float = 20.0

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("hover_s", 0.0, 10.0),
            ("transfer_speed_m_s", 0.01, 0.5),
            ("approach_speed_m_s", 0.001, 0.2),
            ("contact_n", 0.1, 20.0),
            ("retreat_m", 0.005, 0.3),
            ("retreat_speed_m_s", 0.001, 0.3),
            ("stuck_fy_n", 0.5, 100.0),
            ("stuck_s", 0.0, 5.0),
            ("stuck_retreat_s", 0.0, 30.0),
            ("press_min_n", 0.0, 5.0),
            ("press_max_n", 1.0, 100.0),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{name} must be in [{lo}, {hi}], got {value}")


class RollingController:
    """One phase's stages; ``start`` it over the first stroke's start, then ``step`` every tick."""

    def __init__(self, cfg: RollingControlConfig) -> None:
        self.cfg = cfg
        self.kf = ForceKalman(cfg.kalman)
        self.hybrid = HybridForcePosition(cfg.hybrid)
        self.transition = ControllerTransition(cfg.transition)
        self.stage = Stage.DONE
        self.beta = 0.0  # the transition's β (1: the hybrid controller has the command)
        self.x_imp = np.zeros(3)  # the impedance's target off the dough (set by ``hold``)
        self._from, self._to = np.zeros(3), np.zeros(3)  # the transfer to the hover point
        self._transfer_s = 0.0
        self.t_stage = 0.0  # when the current stage began
        self.t_roll = math.nan  # when ROLL began
        self.stuck = False  # the pin was stuck in this phase
        self.t_stuck: float | None = None
        self._above_s = 0.0
        # while the operator corrects (γ = 1 of P2 (11)) a stuck pin is theirs to free: the
        # roll is not given up under their hand
        self.operator_in_loop = False
        self._u_imp, self._u_hyb, self._u = np.zeros(3), np.zeros(3), np.zeros(3)
        self.f_d = np.zeros(3)  # the force reference actually used (pressing clipped)

    def hold(self, x: np.ndarray) -> None:
        """Hold the tool at ``x`` (3,) until a phase starts (before any, and between them)."""
        self.x_imp[:] = x
        self.stage = Stage.DONE

    def start(self, t: float, above: np.ndarray) -> None:
        """Begin a phase at time ``t``: move from the held point to ``above`` (3,), over the
        first stroke's start, and hover there."""
        self._from[:] = self.x_imp
        self._to[:] = above
        dist = float(np.linalg.norm(self._to - self._from))
        # minimum jerk: its peak speed is 1.875 × its mean
        self._transfer_s = 1.875 * dist / self.cfg.transfer_speed_m_s
        self.hybrid.reset()
        self.kf.reset()
        self.stuck, self.t_stuck, self._above_s = False, None, 0.0
        self.t_roll = math.nan
        self._enter(Stage.HOVER, t)

    def _enter(self, stage: Stage, t: float) -> None:
        self.stage, self.t_stage = stage, t
        if stage in (Stage.TRANSITION_IN, Stage.TRANSITION_OUT):
            self.transition.start(t)
        if stage == Stage.ROLL:
            self.t_roll = t

    @property
    def rolling(self) -> bool:
        """Whether the stroke reference drives the tool (ROLL, and the transitions' x-y)."""
        return self.stage in (Stage.TRANSITION_IN, Stage.ROLL, Stage.TRANSITION_OUT)

    def end_roll(self, t: float) -> None:
        """The stroke reference is done: blend back to the impedance and retreat."""
        if self.stage in (Stage.TRANSITION_IN, Stage.ROLL):
            self._enter(Stage.TRANSITION_OUT, t)

    def sense(self, f_raw: np.ndarray, dt: float) -> np.ndarray:
        """Filter this tick's sensed force (P2 §III.C); the filtered force is ``self.kf.f``."""
        return self.kf.step(f_raw, dt)

    def step(self, t, dt, x, xd, x_d, xd_d, f_d) -> np.ndarray:
        """The task force (3,) at time ``t`` for the tool at ``x``, ``xd``, given the stroke
        reference (``x_d``, ``xd_d``, ``f_d``, used while rolling) and the force ``sense``d
        this tick."""
        cfg, f = self.cfg, self.kf.f
        self._advance(t, dt, x, f)
        k, d = cfg.impedance.k_n_m, cfg.impedance.d_n_s_m
        np.multiply(self.x_imp - x, k, out=self._u_imp)
        self._u_imp -= d * xd
        if not self.rolling:
            self.beta = 0.0
            return self._u_imp
        b = self.transition.beta(t)
        self.beta = b if self.stage == Stage.TRANSITION_IN else 1.0
        if self.stage == Stage.TRANSITION_OUT:
            self.beta = 1.0 - b
        self.f_d[:] = f_d
        self.f_d[2] = min(max(f_d[2], -cfg.press_max_n), -cfg.press_min_n)  # the pin presses
        self._u_hyb[:] = self.hybrid.step(x, xd, x_d, xd_d, self.f_d, f, dt, integrate=self.beta)
        if self.stage == Stage.TRANSITION_IN:  # the impedance keeps the approach's x-y
            self._u_imp[:2] = k * (x_d[:2] - x[:2]) + d * (xd_d[:2] - xd[:2])
        np.multiply(self._u_imp, 1.0 - self.beta, out=self._u)
        self._u += self.beta * self._u_hyb
        return self._u

    def _advance(self, t: float, dt: float, x: np.ndarray, f: np.ndarray) -> None:
        """The stage transitions of this tick."""
        cfg, stage, since = self.cfg, self.stage, t - self.t_stage
        if stage == Stage.HOVER:
            s = since / self._transfer_s if self._transfer_s > 0.0 else 1.0
            b = min(max(s, 0.0), 1.0)
            b = b**3 * (10.0 - 15.0 * b + 6.0 * b * b)  # minimum jerk
            self.x_imp[:] = self._from + b * (self._to - self._from)
            if since >= self._transfer_s + cfg.hover_s:
                self._enter(Stage.APPROACH, t)
        elif stage == Stage.APPROACH:
            self.x_imp[2] -= cfg.approach_speed_m_s * dt
            if f[2] <= -cfg.contact_n:  # the impedance holds its target through the blend
                self._enter(Stage.TRANSITION_IN, t)
        elif stage == Stage.TRANSITION_IN and self.transition.done(t):
            self._enter(Stage.ROLL, t)
        elif stage == Stage.TRANSITION_OUT and self.transition.done(t):
            self._enter(Stage.RETREAT, t)
        elif stage == Stage.RETREAT:
            self.x_imp[2] += cfg.retreat_speed_m_s * dt
            if since * cfg.retreat_speed_m_s >= cfg.retreat_m:
                self._enter(Stage.DONE, t)
        if stage in (Stage.TRANSITION_IN, Stage.ROLL):
            self._watch_stuck(t, dt, f)
        if self.stage == Stage.ROLL:
            self.x_imp[:] = x  # TRANSITION_OUT blends to a hold where the roll ends

    def _watch_stuck(self, t: float, dt: float, f: np.ndarray) -> None:
        """P2 Fig. 8's stuck pin: |f_y| > stuck_fy_n for stuck_s; given up stuck_retreat_s on."""
        cfg = self.cfg
        self._above_s = self._above_s + dt if abs(f[1]) > cfg.stuck_fy_n else 0.0
        if not self.stuck and self._above_s >= cfg.stuck_s:
            self.stuck, self.t_stuck = True, t
        if self.stuck and t - self.t_stuck >= cfg.stuck_retreat_s and not self.operator_in_loop:
            self.end_roll(t)
