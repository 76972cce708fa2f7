"""The online learner of one station: motion and force, sample by sample (P1 §3.2-3.4, §6.1).

Per tick: the oscillators track every dimension of x_s and f_ext,s; Ω is the minimum of the
(half-period averaged) frequencies of the dimensions that really carry periodic content (P1 (10),
SPEC §12); the phase advances at Ω; the DMP weights (motion) and the force weights are updated by
RLS at each filtered sample's own, delayed phase; the DMP (P1 (9)) is integrated to give
x_ref, ẋ_ref, ẍ_ref, and f_ref = γ_f(s) (P1 (17)).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from student_station.learner.afo import Oscillators
from student_station.learner.basis import PeriodicBasis
from student_station.learner.config import LearnerConfig
from student_station.learner.dmp import dmp_acceleration, dmp_target
from student_station.learner.rls import LocalRLS
from student_station.learner.skill import Skill
from student_station.learner.svf import StateVariableFilter

N_MOTION = 3
N_FORCE = 3
GROUP = np.array([0] * N_MOTION + [1] * N_FORCE)  # 0: motion, 1: force
TWO_PI = 2.0 * math.pi
# Longest gap filled in: past the VM stalls seen (up to 0.1 s; past the 0.1 s peer timeout
# learning is frozen anyway), and its fill (about 50 µs a sample) stays within the real-time
# loop's 10 ms catch-up
MAX_FILL_S = 0.15


class LearnerOutput(NamedTuple):
    """One tick of the learner (base frame, SI)."""

    x_ref: np.ndarray  # (3,) DMP reference position
    xd_ref: np.ndarray  # (3,)
    xdd_ref: np.ndarray  # (3,)
    f_ref: np.ndarray  # (3,) force reference (force applied to the environment)
    Omega: float  # base frequency Ω, rad/s
    omega: np.ndarray  # (6,) averaged ω of each oscillator: x, y, z, fx, fy, fz
    active: np.ndarray  # (6,) bool: dimensions carrying periodic content
    e_m: np.ndarray  # (3,) motion oscillators' error p − p̂ (m), for P1 (21)
    e_f: np.ndarray  # (3,) force oscillators' error (N)
    omega_settle: float  # |Ω − Ω half a period ago| / Ω: how far Ω still is from settled
    lambda_fg: np.ndarray  # (2,) forgetting factors, motion and force


class SkillLearner:
    """Learns a periodic motion and force profile online; see the module docstring."""

    def __init__(self, cfg: LearnerConfig, dt: float) -> None:
        self.cfg = cfg
        self.dt = dt
        self.every = cfg.learn_every
        self.dt_learn = dt * cfg.learn_every
        self.afo = Oscillators(cfg.afo, GROUP, self.dt_learn)
        self.svf = StateVariableFilter(cfg.filter, N_MOTION + N_FORCE)
        self.basis = PeriodicBasis(cfg.dmp)
        self.rls = LocalRLS(cfg.dmp.n_basis, GROUP, cfg.rls.p0)
        # the filter's group delay, plus that of averaging `every` samples into one
        self.delay_s = cfg.filter.delay_s + 0.5 * (cfg.learn_every - 1) * dt
        self._acc = np.zeros(N_MOTION + N_FORCE)
        self._acc_n = 0
        self._last_p = np.zeros(N_MOTION + N_FORCE)  # the last sample (x, f), to fill a gap from
        self.Omega = cfg.afo.omega0_rad_s
        # Ω at each learning step over the longest half period (at the frequency floor)
        n_ring = int(math.ceil(math.pi / (cfg.afo.omega_min_rad_s * self.dt_learn))) + 1
        self._Omega_ring = np.full(n_ring, self.Omega)
        self._ring_i = 0
        self.Omega_before = self.Omega
        self.omega_bar = np.full(N_MOTION + N_FORCE, cfg.afo.omega0_rad_s)
        self.active = np.zeros(N_MOTION + N_FORCE, dtype=bool)
        self.s = 0.0  # canonical phase, ṡ = Ω
        self.lead = -1  # the oscillator whose frequency is Ω, to which s is phase-locked
        self._lead_offset = 0.0
        self.x_ref = None  # DMP state, set at the first sample
        self.xd_ref = np.zeros(N_MOTION)
        self.xdd_ref = np.zeros(N_MOTION)
        self.f_ref = np.zeros(N_FORCE)
        self.rls_err2 = np.ones(2)  # low-passed squared relative RLS error, per group
        self.target_ms = np.full(2, 1e-12)  # low-passed mean square of the RLS targets
        self.lambda_fg = np.ones(2)

    # -- Ω from the oscillators ---------------------------------------------------------------
    def _update_omega(self, gate: float) -> None:
        afo, cfg = self.afo, self.cfg.afo
        # the frequency of each input: the per-period rate of its signal phase (θ − φ), right
        # even where ω is biased or ripples; a whole period also removes the θ, 2θ ripple
        self.omega_bar = afo.rate
        fitted = afo.amplitude().reshape(2, 3)  # rows: motion, force
        signal = np.sqrt(2.0 * afo.amp2).reshape(2, 3)
        floor = afo.floor.reshape(2, 3)
        thr = np.maximum(floor, cfg.active_ratio * fitted.max(axis=1, keepdims=True))
        thr_sig = np.maximum(floor, cfg.active_ratio * signal.max(axis=1, keepdims=True))
        active = ((fitted >= thr) & (signal >= thr_sig)).ravel()
        self.active = active
        # P1 (10): the slowest of the motion dimensions that really move (the force ones only
        # when nothing moves, a skill of pressing in place). The force oscillators read the
        # contact force, whose per-period rate was measured 1-2% low and noisy in teleoperation
        # where the motion read the truth: with them in the minimum, the autonomous skill
        # drifted out of phase with the operator within seconds.
        candidates = active.copy()
        if candidates[:N_MOTION].any():
            candidates[N_MOTION:] = False
        # ... and of those, the locked ones if any is: an axis that stops at a skill switch
        # (the x of a line after a circle) stays "active" while its fit decays, its error then
        # sits at its own frequency (unlocked) and its phase rate sinks to the floor, pinning Ω
        if (candidates & afo.locked).any():
            candidates &= afo.locked
        if candidates.any() and gate > 0.0:
            rates = np.where(candidates, self.omega_bar, np.inf)
            lead = int(np.argmin(rates))
            Omega = max(float(rates[lead]), cfg.omega_min_rad_s)
            self.Omega += gate * (Omega - self.Omega)  # frozen with the rest at η = 1
            if lead != self.lead:  # keep s continuous when another oscillator leads
                self.lead = lead
                self._lead_offset = afo.signal_phase()[lead] - self.s
        # Ω half a period ago: how far Ω moved since says whether it has settled (each rate is
        # already a per-period mean, free of the 2θ ripple)
        if gate > 0.0:
            ring = self._Omega_ring
            self._ring_i = (self._ring_i + 1) % len(ring)
            ring[self._ring_i] = self.Omega
            back = min(int(round(math.pi / (self.Omega * self.dt_learn))), len(ring) - 1)
            self.Omega_before = ring[self._ring_i - back]

    # -- forgetting factor from the RLS error, P1 (27) ----------------------------------------
    def _update_lambda(self, target: np.ndarray, fit: np.ndarray, gate: float) -> None:
        rls = self.cfg.rls
        rate = min(self.Omega * self.dt_learn / (TWO_PI * rls.error_tau_periods), 1.0) * gate
        err2 = ((target - fit) ** 2).reshape(2, 3).mean(axis=1)  # per group
        t2 = (target * target).reshape(2, 3).mean(axis=1)
        self.target_ms += rate * (t2 - self.target_ms)
        rel = err2 / np.maximum(self.target_ms, 1e-12)
        self.rls_err2 += rate * (rel - self.rls_err2)
        if rls.fixed_k is not None:
            k = np.full(2, rls.fixed_k)
        else:
            k_short, k_long = rls.k_periods
            level = np.minimum(np.sqrt(self.rls_err2) / rls.error_large, 1.0)
            k = k_long * (k_short / k_long) ** level  # log-interpolated memory
        self.lambda_fg = 1.0 - self.Omega * self.dt_learn / (TWO_PI * k)

    # -- one tick --------------------------------------------------------------------------
    def step(self, x: np.ndarray, f: np.ndarray, eta: float, dt: float) -> LearnerOutput:
        """Learn from the measured position ``x`` and contact force ``f`` (3,) at autonomy
        ``eta``; return the reference for this tick. Learning runs on the mean of every
        ``learn_every`` samples; the reference is produced every tick.

        A ``dt`` of n > 1 sample periods says the n − 1 samples before this one were missed
        (the station coasted through a stall): they are filled in on the straight line from
        the last sample, so the oscillators and the phase keep the demonstration's time. A
        skipped sample otherwise shortens the learner's clock: a station that misses 4% of
        its ticks learns an Ω 4% high. A gap over ``MAX_FILL_S``, or one before the first
        sample, is not filled: the learner goes on as though it had not happened."""
        n = int(round(dt / self.dt))
        if n > 1:
            if self.x_ref is not None and dt <= MAX_FILL_S:
                p0 = self._last_p.copy()
                p1 = np.concatenate((x, f))
                for i in range(1, n):
                    p = p0 + (i / n) * (p1 - p0)
                    self._sample(p[:N_MOTION], p[N_MOTION:], eta)
                    self._advance(self.dt)
                dt -= (n - 1) * self.dt  # one period (or what a span of no whole number leaves)
            else:
                dt = self.dt
        self._sample(x, f, eta)
        self._advance(dt)
        return self._output()

    def _sample(self, x: np.ndarray, f: np.ndarray, eta: float) -> None:
        if self.x_ref is None:
            self.x_ref = np.array(x, dtype=float)
        p = self._last_p
        p[:N_MOTION] = x
        p[N_MOTION:] = f
        self._acc += p
        self._acc_n += 1
        if self._acc_n == self.every:
            p = self._acc / self.every
            self._acc[:] = 0.0
            self._acc_n = 0
            self._learn(p, eta, self.dt_learn)

    def _learn(self, p: np.ndarray, eta: float, dt: float) -> None:
        cfg = self.cfg.dmp
        gate = 1.0 - eta
        self.afo.step(p, eta, dt)
        self._update_omega(max(1.0 - eta / self.cfg.omega_commit_eta, 0.0))
        self.svf.step(p, dt)
        Omega = self.Omega
        # a slow lock (about two periods) of s onto the leading oscillator's phase, so that s
        # cannot drift against the demonstration while Ω is still settling
        if self.lead >= 0:
            err = self.afo.signal_phase()[self.lead] - self._lead_offset - self.s
            lock = (err + math.pi) % TWO_PI - math.pi
            self.s += Omega / (2.0 * TWO_PI) * lock * gate * dt
        g = self.afo.alpha[:N_MOTION, 0]  # anchor x_g: the oscillators' offsets
        # RLS targets at the filtered samples' own (delayed) phase, P1 (16)-(17)
        xf, vf, af = self.svf.x, self.svf.v, self.svf.a
        target = np.empty(N_MOTION + N_FORCE)
        target[:N_MOTION] = dmp_target(xf[:N_MOTION], vf[:N_MOTION], af[:N_MOTION], g, Omega, cfg)
        target[N_MOTION:] = xf[N_MOTION:]
        psi_d = self.basis(self.s - Omega * self.delay_s)
        fit = self.basis.forcing(self.rls.W, psi_d)
        self._update_lambda(target, fit, gate)
        self.rls.update(psi_d, target, self.lambda_fg, gate)

    def _advance(self, dt: float) -> None:
        """ṡ = Ω; the DMP (9) and the force profile at the current phase."""
        cfg = self.cfg.dmp
        Omega = self.Omega
        self.s += Omega * dt
        g = self.afo.alpha[:N_MOTION, 0]
        gamma = self.basis.forcing(self.rls.W, self.basis(self.s))
        self.xdd_ref = dmp_acceleration(self.x_ref, self.xd_ref, g, gamma[:N_MOTION], Omega, cfg)
        self.xd_ref = self.xd_ref + dt * self.xdd_ref
        self.x_ref = self.x_ref + dt * self.xd_ref
        self.f_ref = gamma[N_MOTION:]

    def _output(self) -> LearnerOutput:
        Omega = self.Omega
        return LearnerOutput(
            self.x_ref,
            self.xd_ref,
            self.xdd_ref,
            self.f_ref,
            Omega,
            self.omega_bar.copy(),
            self.active.copy(),
            self.afo.err[:N_MOTION].copy(),
            self.afo.err[N_MOTION:].copy(),
            abs(Omega - self.Omega_before) / Omega,
            self.lambda_fg.copy(),
        )

    def snapshot(self) -> dict[str, np.ndarray | float]:
        """What the dashboard shows of the learner (copies)."""
        afo = self.afo
        return {
            "Omega": self.Omega,
            "omega": self.omega_bar.copy(),
            "active": self.active.copy(),
            "amplitude": afo.amplitude(),
            "offset": afo.alpha[:, 0].copy(),
            "drive": afo.drive.copy(),
            "lambda_fg": self.lambda_fg.copy(),
            "w_motion": self.rls.W[:N_MOTION].copy(),
            "w_force": self.rls.W[N_MOTION:].copy(),
            "phase": self.s,
        }

    # -- the learned skill ------------------------------------------------------------------
    def load(self, skill: Skill) -> None:
        """Start from a saved skill: its weights, Ω, anchor and phase. The DMP state starts at
        the robot's own position (first sample) and joins the skill's limit cycle from there;
        the oscillators start at Ω and relearn whatever is demonstrated next."""
        if skill.dmp.n_basis != self.cfg.dmp.n_basis:
            raise ValueError(
                f"skill has {skill.dmp.n_basis} basis functions, the learner {self.cfg.dmp.n_basis}"
            )
        self.rls.W[:N_MOTION] = skill.w_motion
        self.rls.W[N_MOTION:] = skill.w_force
        self.Omega = skill.omega
        self._Omega_ring[:] = skill.omega
        self.Omega_before = skill.omega
        self.omega_bar[:] = skill.omega
        self.afo.omega[:] = skill.omega
        self.afo.rate[:] = skill.omega
        self.afo.alpha[:N_MOTION, 0] = skill.anchor
        self.s = skill.phase
        self.x_ref = None
        self.xd_ref = np.zeros(N_MOTION)

    def skill(self) -> Skill:
        """A frozen copy of what has been learned, playable by :class:`SkillPlayer`."""
        return Skill(
            omega=self.Omega,
            anchor=self.afo.alpha[:N_MOTION, 0].copy(),
            w_motion=self.rls.W[:N_MOTION].copy(),
            w_force=self.rls.W[N_MOTION:].copy(),
            phase=self.s,
            x0=np.array(self.x_ref, dtype=float),
            xd0=self.xd_ref.copy(),
            dmp=self.cfg.dmp,
        )
