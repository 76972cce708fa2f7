"""Adaptive frequency oscillators, one per dimension, vectorised (P1 (22)-(26), §6.1.2).

Each oscillator i fits p̂_i = Σ_{k=0..M} α_ik cos kθ_i + β_ik sin kθ_i to its input p_i and
adapts its phase θ_i and frequency ω_i to it. The coupling ν and learning rate μ shrink as the
oscillator's error falls (P1 §6.1.2). The error that drives them is the part of the AFO error
p − p̂ at the oscillator's own frequency (its sin θ and cos θ components, averaged over one
period): it vanishes once the oscillator is locked and its amplitude fitted, whatever harmonics
the signal has; the raw residual of a non-sinusoidal signal would keep ν high and let the phase
wander (seen with 30-40% second or third harmonics).

The offset α_0 is the input's own mean over the oscillator's last period (rather than learned
by (26) from a start at the first sample: a demonstration that starts at an extreme of its
range then carries an offset error of a whole amplitude into the first periods).

The frequency is acquired with P1's M Fourier terms (M = 1: no sub-harmonic locking). Once an
oscillator is locked, harmonics M+1 … ``locked_harmonics`` join its fit, so the signal's own
harmonics leave the error that drives its phase (they are the cause of the wander above).
"""

from __future__ import annotations

import math

import numpy as np

from student_station.learner.config import AFOConfig
from student_station.learner.window import PeriodMean


class Oscillators:
    """``n`` oscillators; ``group[i]`` is 0 for motion and 1 for force (amplitude floors)."""

    def __init__(self, cfg: AFOConfig, group: np.ndarray, dt: float) -> None:
        self.cfg = cfg
        n = len(group)
        self.group = np.asarray(group, dtype=int)
        k_max = max(cfg.harmonics, cfg.locked_harmonics)
        self.k = np.arange(k_max + 1, dtype=float)  # 0..K
        self._base = self.k <= cfg.harmonics  # the terms always fitted (0..M)
        self.locked = np.zeros(n, dtype=bool)
        self.terms = np.tile(self._base, (n, 1))  # terms in use per oscillator
        self.theta = np.zeros(n)  # wrapped to [0, 2π)
        self.theta_u = np.zeros(n)  # unwrapped θ
        self.phi_u = np.zeros(n)  # unwrapped phase of the fitted harmonic 1, atan2(β_1, α_1)
        self.omega = np.full(n, cfg.omega0_rad_s)
        self.alpha = np.zeros((n, k_max + 1))  # α_0 is the offset
        self.beta = np.zeros((n, k_max + 1))
        self.err = np.zeros(n)  # p − p̂
        self.drive = np.ones(n)  # in [0, 1]: how far from locked and fitted
        max_window = int(math.ceil(2 * math.pi / (cfg.omega_min_rad_s * dt)))
        # one ring of per-period means for: e_n sin θ, e_n cos θ (the drive), p (the offset),
        # and the rate of the signal phase (the frequency); each lags one tick
        self._means = PeriodMean(4 * n, max_window)
        self._avg = np.zeros(4 * n)
        self._fund_in = np.zeros(4 * n)
        self.rate = np.full(n, cfg.omega0_rad_s)  # per-period frequency of each input
        self._n = n
        self.amp2 = np.zeros(n)  # low-passed squared deviation from the offset
        self.floor = np.asarray(cfg.amplitude_floor)[self.group]

    def amplitude(self) -> np.ndarray:
        """Fitted amplitude of the oscillator's harmonic 1: its periodic content."""
        return np.hypot(self.alpha[:, 1], self.beta[:, 1])

    def step(self, p: np.ndarray, eta: float, dt: float) -> np.ndarray:
        """Advance by ``dt`` on input ``p`` with learning gated by (1 − η); returns p̂."""
        cfg, n = self.cfg, self._n
        avg = self._avg
        if self._means.count == 0:
            avg[2 * n : 3 * n] = p
        if eta < 1.0:  # frozen with the rest at η = 1
            self.alpha[:, 0] += (1.0 - eta) * (avg[2 * n : 3 * n] - self.alpha[:, 0])
        kt = self.k[None, :] * self.theta[:, None]
        cos_kt, sin_kt = np.cos(kt) * self.terms, np.sin(kt) * self.terms
        p_hat = (self.alpha * cos_kt + self.beta * sin_kt).sum(axis=1)  # (25)
        e = p - p_hat  # (24)
        self.err = e
        dev = p - self.alpha[:, 0]
        # running scale of the signal (≈ 1.5 periods of memory at the current ω)
        a_rate = min(self.omega.mean() * dt / (3.0 * math.pi), 1.0)
        self.amp2 += a_rate * (dev * dev - self.amp2)
        scale = np.maximum(np.sqrt(2.0 * self.amp2), self.floor)
        e_n = e / scale
        sin_t = sin_kt[:, 1]
        self.drive = np.minimum(2.0 * np.hypot(avg[:n], avg[n : 2 * n]) / cfg.error_full, 1.0)
        locked = np.where(self.locked, self.drive < cfg.unlock_drive, self.drive < cfg.lock_drive)
        if eta < 1.0 and not np.array_equal(locked, self.locked):  # frozen at η = 1
            self.locked = locked
            self.terms = self._base[None, :] | locked[:, None]
            self.alpha *= self.terms  # an unlocked oscillator drops its extra harmonics
            self.beta *= self.terms
        nu = cfg.nu_range[0] + (cfg.nu_range[1] - cfg.nu_range[0]) * self.drive
        mu = cfg.mu_range[0] + (cfg.mu_range[1] - cfg.mu_range[0]) * self.drive
        gate = 1.0 - eta
        # ν and μ are per radian of the oscillator's own phase (times ω, ω² below), so the
        # oscillator behaves the same at 1 rad/s as at 4 rad/s, measured in periods
        w = self.omega
        coupling = gate * nu * e_n * sin_t
        dtheta = dt * w * (1.0 - coupling)  # (22)
        self.theta += dtheta
        self.theta_u += dtheta
        self.omega -= dt * cfg.omega_gain * w * w * coupling  # (23)
        np.clip(self.omega, cfg.omega_min_rad_s, cfg.omega_max_rad_s, out=self.omega)
        ge = (gate * dt * mu * w * e)[:, None]
        self.alpha[:, 1:] += ge * cos_kt[:, 1:]  # (26), k >= 1
        self.beta[:, 1:] += ge * sin_kt[:, 1:]
        self.theta %= 2.0 * math.pi
        phi = np.arctan2(self.beta[:, 1], self.alpha[:, 1])
        dphi = (phi - self.phi_u + math.pi) % (2.0 * math.pi) - math.pi
        self.phi_u += dphi
        inp = self._fund_in
        inp[:n] = e_n * sin_t
        inp[n : 2 * n] = e_n * cos_kt[:, 1]
        inp[2 * n : 3 * n] = p
        inp[3 * n :] = (dtheta - dphi) / dt
        window = np.maximum(np.rint(2.0 * math.pi / (self.omega * dt)), 1.0).astype(int)
        self._avg = self._means.step(inp, np.tile(window, 4))
        self.rate = self._avg[3 * n :]
        return p_hat

    def signal_phase(self) -> np.ndarray:
        """Unwrapped phase of each input's fitted fundamental, θ − φ (p ≈ R cos(θ − φ) + …).

        Its rate is the frequency of the input even while an oscillator slips against it and
        its Fourier coefficients rotate to follow (which the fit error alone cannot see).
        """
        return self.theta_u - self.phi_u
