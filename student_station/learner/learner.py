"""The online learner of one station: motion and force, sample by sample (P1 §3.2-3.4, §6.1).

Per tick: the oscillators track every dimension of x_s and f_ext,s; Ω is the minimum of the
(half-period averaged) frequencies of the dimensions that really carry periodic content (P1 (10),
); the phase advances at Ω; the DMP weights (motion) and the force weights are updated by
RLS at each filtered sample's own, delayed phase; the DMP (P1 (9)) is integrated to give
x_ref, ẋ_ref, ẍ_ref, and f_ref = γ_f(s) (P1 (17)).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from common.jit import kernel
from student_station.learner.afo import Oscillators
from student_station.learner.basis import PeriodicBasis, basis, forcing
from student_station.learner.config import LearnerConfig
from student_station.learner.dmp import play
from student_station.learner.rls import LocalRLS, rls_update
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
        rls = cfg.rls  # memory in periods: (short, long, error at shortest, fixed or −1)
        fixed = -1.0 if rls.fixed_k is None else rls.fixed_k
        self._k_params = np.array([*rls.k_periods, rls.error_large, fixed])
        n = N_MOTION + N_FORCE
        self._psi = np.zeros(cfg.dmp.n_basis)
        self._gamma, self._target, self._fit = np.zeros(n), np.zeros(n), np.zeros(n)

    # -- Ω from the oscillators ---------------------------------------------------------------
    def _update_omega(self, gate: float) -> None:
        afo, cfg = self.afo, self.cfg.afo
        # the frequency of each input: the per-period rate of its signal phase (θ − φ), right
        # even where ω is biased or ripples; a whole period also removes the θ, 2θ ripple
        self.omega_bar = afo.rate
        lead = lead_oscillator(
            afo.alpha, afo.beta, afo.amp2, afo.floor, afo.locked, afo.rate,
            cfg.active_ratio, N_MOTION, self.active,
        )  # fmt: skip
        if lead >= 0 and gate > 0.0:
            Omega = max(float(afo.rate[lead]), cfg.omega_min_rad_s)
            self.Omega += gate * (Omega - self.Omega)  # frozen with the rest at η = 1
            if lead != self.lead:  # keep s continuous when another oscillator leads
                self.lead = lead
                self._lead_offset = float(afo.theta_u[lead] - afo.phi_u[lead]) - self.s
        # Ω half a period ago: how far Ω moved since says whether it has settled (each rate is
        # already a per-period mean, free of the 2θ ripple)
        if gate > 0.0:
            ring = self._Omega_ring
            self._ring_i = (self._ring_i + 1) % len(ring)
            ring[self._ring_i] = self.Omega
            back = min(int(round(math.pi / (self.Omega * self.dt_learn))), len(ring) - 1)
            self.Omega_before = float(ring[self._ring_i - back])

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
        self.advance(x, f, eta, dt)
        return self._output()

    def advance(self, x: np.ndarray, f: np.ndarray, eta: float, dt: float) -> None:
        """:meth:`step` without building its output: the reference is in ``x_ref``,
        ``xd_ref``, ``xdd_ref``, ``f_ref`` and ``Omega`` until the next call."""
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

    def _sample(self, x: np.ndarray, f: np.ndarray, eta: float) -> None:
        if self.x_ref is None:
            self.x_ref = np.array(x, dtype=float)
        accumulate(x, f, self._last_p, self._acc)
        self._acc_n += 1
        if self._acc_n == self.every:
            p = self._acc / self.every
            self._acc[:] = 0.0
            self._acc_n = 0
            self._learn(p, eta, self.dt_learn)

    def _learn(self, p: np.ndarray, eta: float, dt: float) -> None:
        cfg, rls = self.cfg, self.cfg.rls
        gate = 1.0 - eta
        self.afo.step(p, eta, dt)
        self._update_omega(max(1.0 - eta / cfg.omega_commit_eta, 0.0))
        self.svf.step(p, dt)
        Omega = self.Omega
        # a slow lock (about two periods) of s onto the leading oscillator's phase, so that s
        # cannot drift against the demonstration while Ω is still settling
        if self.lead >= 0:
            afo = self.afo
            phase = float(afo.theta_u[self.lead] - afo.phi_u[self.lead])
            lock = (phase - self._lead_offset - self.s + math.pi) % TWO_PI - math.pi
            self.s += Omega / (2.0 * TWO_PI) * lock * gate * dt
        # the RLS targets at the filtered samples' own (delayed) phase, P1 (16)-(17), and the
        # forgetting factor from their error, P1 (27)
        rate = min(Omega * dt / (TWO_PI * rls.error_tau_periods), 1.0) * gate
        b = self.basis
        learn_weights(
            self.svf.x, self.svf.v, self.svf.a, self.afo.alpha[:N_MOTION, 0], Omega,
            self.s - Omega * self.delay_s, b.c, b.h, b.r, cfg.dmp.alpha_x, cfg.dmp.beta_x,
            self.rls.W, self.rls.P, self.rls.group, gate, self.rls.p0, rate, self._k_params,
            dt, self.target_ms, self.rls_err2, self.lambda_fg, self._psi, self._target,
            self._fit,
        )  # fmt: skip

    def _advance(self, dt: float) -> None:
        """ṡ = Ω; the DMP (9) and the force profile at the current phase."""
        self.s += self.Omega * dt
        b, dmp = self.basis, self.cfg.dmp
        play(
            self.s, self.Omega, dt, b.c, b.h, b.r, self.rls.W, self.afo.alpha[:N_MOTION, 0],
            dmp.alpha_x, dmp.beta_x, self.x_ref, self.xd_ref, self.xdd_ref, self.f_ref,
            self._psi, self._gamma,
        )  # fmt: skip

    def _output(self) -> LearnerOutput:
        Omega = self.Omega
        return LearnerOutput(
            self.x_ref.copy(),
            self.xd_ref.copy(),
            self.xdd_ref.copy(),
            self.f_ref.copy(),
            Omega,
            self.omega_bar.copy(),
            self.active.copy(),
            self.afo.err[:N_MOTION].copy(),
            self.afo.err[N_MOTION:].copy(),
            abs(Omega - self.Omega_before) / Omega,
            self.lambda_fg.copy(),
        )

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


@kernel("void(f8[:], f8[:], f8[::1], f8[::1])")
def accumulate(x, f, last_p, acc):
    """The sample (x, f) into ``last_p``, and added to the running sum ``acc``."""
    n = x.shape[0]
    for i in range(n):
        last_p[i] = x[i]
        last_p[n + i] = f[i]
    for i in range(last_p.shape[0]):
        acc[i] += last_p[i]


@kernel("i8(f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], b1[::1], f8[::1], f8, i8, b1[::1])")
def lead_oscillator(alpha, beta, amp2, floor, locked, rate, active_ratio, n_motion, active):
    """The oscillator whose frequency is Ω (P1 (10)), or −1; ``active`` receives the
    dimensions that really carry periodic content (fitted fundamental and signal both above
    the floor and ``active_ratio`` of the largest of their group: motion, then force).

    Ω is the slowest of the moving motion dimensions (the force ones only when nothing moves:
    a skill of pressing in place): the contact force's per-period rate reads 1-2% low and
    noisy in teleoperation, where the motion reads the truth. Of those, the locked ones if
    any is: an axis that stops at a skill switch stays "active" while its fit decays, its
    phase rate sinking to the floor, which would pin Ω there."""
    n = alpha.shape[0]
    f_max = np.zeros(2)
    s_max = np.zeros(2)
    for i in range(n):
        g = 0 if i < n_motion else 1
        f_max[g] = max(f_max[g], math.hypot(alpha[i, 1], beta[i, 1]))
        s_max[g] = max(s_max[g], math.sqrt(2.0 * amp2[i]))
    moving = False
    for i in range(n):
        g = 0 if i < n_motion else 1
        fitted = math.hypot(alpha[i, 1], beta[i, 1])
        signal = math.sqrt(2.0 * amp2[i])
        thr = max(floor[i], active_ratio * f_max[g])
        thr_sig = max(floor[i], active_ratio * s_max[g])
        active[i] = fitted >= thr and signal >= thr_sig
        if i < n_motion and active[i]:
            moving = True
    any_locked = False
    for i in range(n):
        if active[i] and (i < n_motion or not moving) and locked[i]:
            any_locked = True
    lead = -1
    best = np.inf
    for i in range(n):
        if active[i] and (i < n_motion or not moving) and (locked[i] or not any_locked):
            if rate[i] < best:
                best = rate[i]
                lead = i
    return lead


@kernel(
    "void(f8[::1], f8[::1], f8[::1], f8[:], f8, f8, f8[::1], f8, f8, f8, f8, f8[:, ::1],"
    " f8[:, ::1], i8[::1], f8, f8, f8, f8[::1], f8, f8[::1], f8[::1], f8[::1], f8[::1],"
    " f8[::1], f8[::1])"
)
def learn_weights(
    xf, vf, af, g, Omega, s_d, c, h, r, alpha_x, beta_x, W, P, group, gate, p0, rate, k_params,
    dt, target_ms, rls_err2, lambda_fg, psi, target, fit,
):  # fmt: skip
    """One RLS sample of the motion and force weights at the delayed phase ``s_d``: the
    targets γ_d (P1 (16) with ẋ/Ω, which does invert (9)) and f_d (17) from the filtered
    samples, the forgetting factor from the fit error (P1 (27), per group: a memory of k
    periods, log-interpolated from long at small error to short at large), then (13)-(15)."""
    n_m = g.shape[0]
    n = xf.shape[0]
    W2 = Omega * Omega
    for i in range(n_m):
        target[i] = af[i] / W2 - alpha_x * (beta_x * (g[i] - xf[i]) - vf[i] / Omega)
    for i in range(n_m, n):
        target[i] = xf[i]
    basis(s_d, c, h, psi)
    forcing(W, psi, r, fit)
    k_short, k_long, error_large, fixed_k = k_params[0], k_params[1], k_params[2], k_params[3]
    for grp in range(target_ms.shape[0]):
        err2 = 0.0
        t2 = 0.0
        m = 0
        for i in range(n):
            if group[i] == grp:
                err2 += (target[i] - fit[i]) ** 2
                t2 += target[i] * target[i]
                m += 1
        target_ms[grp] += rate * (t2 / m - target_ms[grp])
        rel = (err2 / m) / max(target_ms[grp], 1e-12)
        rls_err2[grp] += rate * (rel - rls_err2[grp])
        if fixed_k > 0.0:
            k = fixed_k
        else:
            level = min(math.sqrt(rls_err2[grp]) / error_large, 1.0)
            k = k_long * (k_short / k_long) ** level
        lambda_fg[grp] = 1.0 - Omega * dt / (2.0 * math.pi * k)
    rls_update(W, P, group, psi, target, lambda_fg, gate, p0)
