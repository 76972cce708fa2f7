"""The periodic DMP transformation system, P1 (9)."""

from __future__ import annotations

import numpy as np

from common.jit import kernel
from student_station.learner.basis import basis, forcing
from student_station.learner.config import DMPConfig


def dmp_acceleration(
    x: np.ndarray, xd: np.ndarray, g: np.ndarray, gamma: np.ndarray, Omega: float, cfg: DMPConfig
) -> np.ndarray:
    """ẍ = Ω² (α_x (β_x (x_g − x) − ẋ/Ω) + γ_m(s)), P1 (9)."""
    return Omega * Omega * (cfg.alpha_x * (cfg.beta_x * (g - x) - xd / Omega) + gamma)


def dmp_target(
    x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, g: np.ndarray, Omega: float, cfg: DMPConfig
) -> np.ndarray:
    """γ_d that makes (9) reproduce (x, ẋ, ẍ): P1 (16) with ẋ/Ω, which does invert (9)."""
    return xdd / (Omega * Omega) - cfg.alpha_x * (cfg.beta_x * (g - x) - xd / Omega)


@kernel("void(f8[::1], f8[::1], f8[::1], f8[:], f8[:], f8, f8, f8, f8)")
def dmp_step(x, xd, xdd, g, gamma, Omega, alpha_x, beta_x, dt):
    """One semi-implicit Euler step of P1 (9) in place: ẍ from (x, ẋ), then ẋ, then x."""
    for i in range(x.shape[0]):
        xdd[i] = Omega * Omega * (alpha_x * (beta_x * (g[i] - x[i]) - xd[i] / Omega) + gamma[i])
        xd[i] += dt * xdd[i]
        x[i] += dt * xd[i]


@kernel(
    "void(f8, f8, f8, f8[::1], f8, f8, f8[:, ::1], f8[:], f8, f8, f8[::1], f8[::1], f8[::1],"
    " f8[::1], f8[::1], f8[::1])"
)
def play(s, Omega, dt, c, h, r, W, g, alpha_x, beta_x, x, xd, xdd, f_ref, psi, gamma):
    """The reference at phase ``s``: γ = forcing of the weights W (P1 (11)-(12)), one step of
    the DMP (9) on its motion rows, f_ref = its force rows (P1 (17))."""
    n_m = x.shape[0]
    basis(s, c, h, psi)
    forcing(W, psi, r, gamma)
    dmp_step(x, xd, xdd, g, gamma[:n_m], Omega, alpha_x, beta_x, dt)
    for i in range(f_ref.shape[0]):
        f_ref[i] = gamma[n_m + i]
