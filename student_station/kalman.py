"""Kalman filter of the measured contact force, P2 §III.C (P2 ref [34]).

Per axis, a two-state constant-rate model x = [f, ḟ]: f_k = f_{k−1} + dt ḟ_{k−1}, ḟ driven by
white noise of spectral density q (N²/s³), so Q = q [[dt³/3, dt²/2], [dt²/2, dt]]; the sensor
measures f with white noise of std r (R = r²). The three axes share the model and the sampling
instants, hence one covariance P for all three.

At the nominal dt the filter uses its steady-state gain, precomputed from the discrete Riccati
equation: a few multiply-adds per axis. Any other dt (a span the station coasted through)
runs the time-varying predict/update exactly, and the filter returns to the steady gain once its
covariance has converged back to the steady state.

Pure numpy (and one compiled kernel per path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.jit import kernel


@dataclass(frozen=True)
class ForceKalmanConfig:
    """Process and sensor noise of the force filter, and the nominal sampling period.

    q = 1e3 N²/s³ at r = 0.4 N and 1 kHz: a constant force's noise falls ×4.2 (0.4 → 0.096 N),
    a 5 N step reaches 90% in 19 ms (overshooting by 1 N), a 1 Hz 2 N sine is tracked within
    0.09 N rms, a 3 Hz one within 0.21 N (``tests/test_kalman.py``). A larger q follows faster
    and filters less (1e4: ×3.3, 11 ms).
    """

    q_n2_s3: float = 1e3  # spectral density of the white noise driving ḟ (N²/s³)
    r_n: float = 0.4  # the sensor's noise std per axis (N), SensingConfig.force_noise_n
    dt_s: float = 0.001  # nominal sampling period (s): the steady-state gain is for this dt

    def __post_init__(self) -> None:
        if not (math.isfinite(self.q_n2_s3) and 1e-6 <= self.q_n2_s3 <= 1e9):
            raise ValueError(f"q_n2_s3 must be in [1e-6, 1e9] N²/s³, got {self.q_n2_s3}")
        if not (math.isfinite(self.r_n) and 1e-6 <= self.r_n <= 100.0):
            raise ValueError(f"r_n must be in [1e-6, 100] N, got {self.r_n}")
        if not (math.isfinite(self.dt_s) and 1e-5 <= self.dt_s <= 0.1):
            raise ValueError(f"dt_s must be in [1e-5, 0.1] s, got {self.dt_s}")


# A dt within this relative distance of the nominal one is the nominal dt.
_DT_RTOL = 1e-9
# The covariance counts as converged to the steady state within this relative distance.
_P_RTOL = 1e-13


def steady_state(cfg: ForceKalmanConfig) -> tuple[np.ndarray, np.ndarray]:
    """(P, K): the steady-state posterior covariance [p_ff, p_fḟ, p_ḟḟ] (3,) and gain [k_f, k_ḟ]
    (2,) at the nominal dt, from the filter's discrete algebraic Riccati equation solved by
    structure-preserving doubling (quadratic convergence, whatever the filter's time
    constant)."""
    dt, q, r2 = cfg.dt_s, cfg.q_n2_s3, cfg.r_n**2
    a = np.array([[1.0, 0.0], [dt, 1.0]])  # Fᵀ: the filter's DARE is the dual control one
    g = np.array([[1.0 / r2, 0.0], [0.0, 0.0]])  # H R⁻¹ Hᵀ
    h = q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])  # Q
    for _ in range(100):
        w = np.linalg.inv(np.eye(2) + g @ h)
        a, g, h_next = a @ w @ a, g + a @ w @ g @ a.T, h + a.T @ h @ w @ a
        done = np.all(np.abs(h_next - h) <= 1e-15 * np.abs(h_next).max())
        h = h_next
        if done:
            break
    # h is the prior covariance P⁻; the gain and the posterior follow
    gain = np.array([h[0, 0], h[0, 1]]) / (h[0, 0] + r2)
    p = np.array(
        [(1.0 - gain[0]) * h[0, 0], (1.0 - gain[0]) * h[0, 1], h[1, 1] - gain[1] * h[0, 1]]
    )
    return p, gain


class ForceKalman:
    """Three decoupled [f, ḟ] Kalman filters (x, y, z) of a measured force (N)."""

    def __init__(self, cfg: ForceKalmanConfig) -> None:
        self.cfg = cfg
        self.p_ss, self.gain_ss = steady_state(cfg)
        self._r2 = cfg.r_n**2
        self.f = np.zeros(3)  # the filtered force (N)
        self.rate = np.zeros(3)  # its rate ḟ (N/s)
        self.p = self.p_ss.copy()  # posterior covariance [p_ff, p_fḟ, p_ḟḟ] shared by the axes
        self._gain = np.zeros(2)  # the gain of the last time-varying step
        self.steady = False  # on the steady-state gain (else time-varying)
        self._started = False  # whether f holds an estimate (else the next z initialises it)
        self.reset()

    def reset(self, f0: np.ndarray | None = None) -> None:
        """Start from ``f0`` (3,) N with the steady-state confidence and ḟ = 0, or, if None,
        from the next measurement with the sensor's own uncertainty (time-varying until the
        covariance converges)."""
        self.rate[:] = 0.0
        if f0 is None:
            self.f[:] = 0.0
            self.steady = self._started = False
        else:
            self.f[:] = f0
            self.p[:] = self.p_ss
            self.steady = True
            self._started = True

    def step(self, z: np.ndarray, dt: float) -> np.ndarray:
        """The filtered force (3,) N after measuring ``z`` (3,) N, ``dt`` s after the previous
        measurement. Returns the filter's own array (overwritten by the next step: copy to
        keep); the rate ḟ is in ``self.rate``."""
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        if not self._started:
            self.f[:] = z
            self.p[:] = (self._r2, 0.0, self.p_ss[2])
            self.steady = False
            self._started = True
            return self.f
        nominal = abs(dt - self.cfg.dt_s) <= _DT_RTOL * self.cfg.dt_s
        if nominal and self.steady:
            kf_predict_correct(
                np.asarray(z, dtype=float), self.cfg.dt_s, self.gain_ss, self.f, self.rate
            )
            return self.f
        kf_covariance(dt, self.cfg.q_n2_s3, self._r2, self.p, self._gain)
        kf_predict_correct(np.asarray(z, dtype=float), dt, self._gain, self.f, self.rate)
        self.steady = nominal and bool(
            np.all(np.abs(self.p - self.p_ss) <= _P_RTOL * np.abs(self.p_ss))
        )
        if self.steady:
            self.p[:] = self.p_ss
        return self.f


@kernel("void(in1, f8, f8[::1], f8[::1], f8[::1])")
def kf_predict_correct(z, dt, gain, f, rate):
    """Predict over dt with the constant-rate model, then correct with gain [k_f, k_ḟ]."""
    k_f, k_r = gain[0], gain[1]
    for i in range(3):
        f_pred = f[i] + dt * rate[i]
        e = z[i] - f_pred  # innovation
        f[i] = f_pred + k_f * e
        rate[i] = rate[i] + k_r * e


@kernel("void(f8, f8, f8, f8[::1], f8[::1])")
def kf_covariance(dt, q, r2, p, gain):
    """One time-varying Riccati step: P⁻ = F P Fᵀ + Q(dt), K = P⁻Hᵀ/(HP⁻Hᵀ + R),
    P = (I − KH) P⁻, with F = [[1, dt], [0, 1]], H = [1, 0]; P as [p_ff, p_fḟ, p_ḟḟ]."""
    a, b, c = p[0], p[1], p[2]
    a_pred = a + 2.0 * dt * b + dt * dt * c + q * dt * dt * dt / 3.0
    b_pred = b + dt * c + q * dt * dt / 2.0
    c_pred = c + q * dt
    s = a_pred + r2  # innovation variance
    k_f = a_pred / s
    k_r = b_pred / s
    p[0] = (1.0 - k_f) * a_pred
    p[1] = (1.0 - k_f) * b_pred
    p[2] = c_pred - k_r * b_pred
    gain[0] = k_f
    gain[1] = k_r
