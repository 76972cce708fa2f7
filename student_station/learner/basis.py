"""Periodic radial basis functions on the phase, P1 (11)-(12)."""

from __future__ import annotations

import math

import numpy as np

from common.jit import kernel
from student_station.learner.config import DMPConfig


class PeriodicBasis:
    """ψ_i(s) = exp(h (cos(s − c_i) − 1)), c_i = 2π i / N."""

    def __init__(self, cfg: DMPConfig) -> None:
        self.n = cfg.n_basis
        self.h = cfg.h
        self.c = 2.0 * math.pi * np.arange(cfg.n_basis) / cfg.n_basis
        self.r = cfg.r

    def __call__(self, s: float) -> np.ndarray:
        psi = np.empty(self.n)
        basis(s, self.c, self.h, psi)
        return psi

    def forcing(self, W: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """γ = r Σ w_i ψ_i / Σ ψ_i for each row of W (n, N)."""
        out = np.empty(W.shape[0])
        forcing(np.ascontiguousarray(W, dtype=float), psi, self.r, out)
        return out


@kernel("void(f8, f8[::1], f8, f8[::1])")
def basis(s, c, h, psi):
    """ψ_i(s) of P1 (11) into ``psi``."""
    for i in range(c.shape[0]):
        psi[i] = math.exp(h * (math.cos(s - c[i]) - 1.0))


@kernel("void(f8[:, ::1], f8[::1], f8, f8[::1])")
def forcing(W, psi, r, out):
    """γ = r Σ w_i ψ_i / Σ ψ_i for each row of W, P1 (12), into ``out``."""
    total = 0.0
    for i in range(psi.shape[0]):
        total += psi[i]
    scale = r / total
    for d in range(W.shape[0]):
        acc = 0.0
        for i in range(psi.shape[0]):
            acc += W[d, i] * psi[i]
        out[d] = scale * acc
