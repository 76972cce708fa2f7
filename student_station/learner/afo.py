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

from common.jit import kernel
from student_station.learner.config import AFOConfig
from student_station.learner.window import PeriodMean, period_mean_step

TWO_PI = 2.0 * math.pi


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
        self.rate = self._avg[3 * n :]  # per-period frequency of each input (a view)
        self.rate[:] = cfg.omega0_rad_s
        self._n = n
        self.amp2 = np.zeros(n)  # low-passed squared deviation from the offset
        self.floor = np.asarray(cfg.amplitude_floor, dtype=float)[self.group]
        self.p_hat = np.zeros(n)
        # the scalar parameters of the kernel, in its order
        self._params = np.array(
            [
                cfg.error_full,
                cfg.unlock_drive,
                cfg.lock_drive,
                cfg.nu_range[0],
                cfg.nu_range[1],
                cfg.mu_range[0],
                cfg.mu_range[1],
                cfg.omega_min_rad_s,
                cfg.omega_max_rad_s,
                *cfg.unexplained_range,
                *cfg.omega_gain,
            ]
        )
        self._scratch = np.zeros((4, 4 * n))
        self._trig = np.zeros((2, n, k_max + 1))

    def amplitude(self) -> np.ndarray:
        """Fitted amplitude of the oscillator's harmonic 1: its periodic content."""
        return np.hypot(self.alpha[:, 1], self.beta[:, 1])

    def step(self, p: np.ndarray, eta: float, dt: float) -> np.ndarray:
        """Advance by ``dt`` on input ``p`` with learning gated by (1 − η); returns p̂."""
        means = self._means
        means.i = afo_step(
            p,
            eta,
            dt,
            self._params,
            self.k,
            self._base,
            self.locked,
            self.terms,
            self.theta,
            self.theta_u,
            self.phi_u,
            self.omega,
            self.alpha,
            self.beta,
            self.err,
            self.drive,
            self.amp2,
            self.floor,
            self._avg,
            self.p_hat,
            means.cum,
            means.i,
            means.count,
            self._scratch,
            self._trig,
        )
        means.count += 1
        return self.p_hat

    def signal_phase(self) -> np.ndarray:
        """Unwrapped phase of each input's fitted fundamental, θ − φ (p ≈ R cos(θ − φ) + …).

        Its rate is the frequency of the input even while an oscillator slips against it and
        its Fourier coefficients rotate to follow (which the fit error alone cannot see).
        """
        return self.theta_u - self.phi_u


@kernel(
    "i8(f8[::1], f8, f8, f8[::1], f8[::1], b1[::1], b1[::1], b1[:, ::1], f8[::1], f8[::1],"
    " f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1],"
    " f8[::1], f8[:, ::1], i8, i8, f8[:, ::1], f8[:, :, ::1])"
)
def afo_step(
    p, eta, dt, params, k, base, locked, terms, theta, theta_u, phi_u, omega, alpha, beta,
    err, drive, amp2, floor, avg, p_hat, cum, ring_i, count, scratch, trig,
):  # fmt: skip
    """One step of P1 (22)-(26) for every oscillator, in place; returns the ring's new index.
    ``avg`` holds the per-period means of the last step (drive, offset, phase rate) and
    receives this step's; ``cum``, ``ring_i``, ``count`` are its :class:`PeriodMean`;
    ``scratch`` (4, 4n) and ``trig`` (2, n, K) are work space."""
    error_full, unlock_drive, lock_drive = params[0], params[1], params[2]
    nu0, nu1, mu0, mu1 = params[3], params[4], params[5], params[6]
    omega_min, omega_max = params[7], params[8]
    u_lo, u_hi, og0, og1 = params[9], params[10], params[11], params[12]
    n, K = alpha.shape
    inp, window, e_n, lost = scratch[0], scratch[1], scratch[2], scratch[3]
    cos_kt, sin_kt = trig[0], trig[1]
    if count == 0:
        for i in range(n):
            avg[2 * n + i] = p[i]
    gate = 1.0 - eta
    if eta < 1.0:  # the offset: the input's own mean over the last period; frozen at η = 1
        for i in range(n):
            alpha[i, 0] += gate * (avg[2 * n + i] - alpha[i, 0])
    w_mean = 0.0
    for i in range(n):
        w_mean += omega[i]
    # running scale of the signal (≈ 1.5 periods of memory at the current ω)
    a_rate = min(w_mean / n * dt / (3.0 * math.pi), 1.0)
    for i in range(n):
        ph = 0.0
        for j in range(K):  # the terms in use (the always-fitted harmonic 1 among them)
            if terms[i, j]:
                c, s = math.cos(k[j] * theta[i]), math.sin(k[j] * theta[i])
                ph += alpha[i, j] * c + beta[i, j] * s
            else:
                c = s = 0.0
            cos_kt[i, j], sin_kt[i, j] = c, s
        p_hat[i] = ph  # (25)
        err[i] = p[i] - ph  # (24)
        dev = p[i] - alpha[i, 0]
        amp2[i] += a_rate * (dev * dev - amp2[i])
        e_n[i] = err[i] / max(math.sqrt(2.0 * amp2[i]), floor[i])
    # the drive: the error's part at the oscillator's own frequency, over its last period
    # ... raised while the fitted fundamental leaves much of the signal unexplained: an
    # oscillator whose frequency the signal has left sees no error at its own frequency
    changed = False
    for i in range(n):
        drive[i] = min(2.0 * math.hypot(avg[i], avg[n + i]) / error_full, 1.0)
        signal = math.sqrt(2.0 * amp2[i])
        lost[i] = 0.0
        if signal > floor[i]:
            u = 1.0 - math.hypot(alpha[i, 1], beta[i, 1]) / signal
            lost[i] = min(max((u - u_lo) / (u_hi - u_lo), 0.0), 1.0)
            drive[i] = max(drive[i], lost[i])
        if (drive[i] < unlock_drive if locked[i] else drive[i] < lock_drive) != locked[i]:
            changed = True
    if eta < 1.0 and changed:  # frozen at η = 1; an unlocked one drops its extra harmonics
        for i in range(n):
            locked[i] = drive[i] < unlock_drive if locked[i] else drive[i] < lock_drive
            for j in range(K):
                terms[i, j] = base[j] or locked[i]
                if not terms[i, j]:
                    alpha[i, j] = 0.0
                    beta[i, j] = 0.0
    for i in range(n):
        # ν and μ are per radian of the oscillator's own phase (times ω, ω² below), so the
        # oscillator behaves the same at 1 rad/s as at 4 rad/s, measured in periods
        nu = nu0 + (nu1 - nu0) * drive[i]
        mu = mu0 + (mu1 - mu0) * drive[i]
        omega_gain = og0 + (og1 - og0) * lost[i]
        w = omega[i]
        coupling = gate * nu * e_n[i] * sin_kt[i, 1]
        dtheta = dt * w * (1.0 - coupling)  # (22)
        theta_u[i] += dtheta
        w = min(max(w - dt * omega_gain * w * w * coupling, omega_min), omega_max)  # (23)
        omega[i] = w
        ge = gate * dt * mu * w * err[i]
        for j in range(1, K):  # (26), k >= 1
            alpha[i, j] += ge * cos_kt[i, j]
            beta[i, j] += ge * sin_kt[i, j]
        theta[i] = (theta[i] + dtheta) % TWO_PI
        phi = math.atan2(beta[i, 1], alpha[i, 1])
        dphi = (phi - phi_u[i] + math.pi) % TWO_PI - math.pi
        phi_u[i] += dphi
        inp[i] = e_n[i] * sin_kt[i, 1]
        inp[n + i] = e_n[i] * cos_kt[i, 1]
        inp[2 * n + i] = p[i]
        inp[3 * n + i] = (dtheta - dphi) / dt
        win = max(np.rint(TWO_PI / (w * dt)), 1.0)
        for g in range(4):
            window[g * n + i] = win
    return period_mean_step(cum, ring_i, count, inp, window, avg)
