"""Periodic radial basis functions on the phase, P1 (11)-(12)."""

from __future__ import annotations

import math

import numpy as np

from student_station.learner.config import DMPConfig


class PeriodicBasis:
    """ψ_i(s) = exp(h (cos(s − c_i) − 1)), c_i = 2π i / N."""

    def __init__(self, cfg: DMPConfig) -> None:
        self.n = cfg.n_basis
        self.h = cfg.h
        self.c = 2.0 * math.pi * np.arange(cfg.n_basis) / cfg.n_basis
        self.r = cfg.r

    def __call__(self, s: float) -> np.ndarray:
        return np.exp(self.h * (np.cos(s - self.c) - 1.0))

    def forcing(self, W: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """γ = r Σ w_i ψ_i / Σ ψ_i for each row of W (n, N)."""
        return (self.r / psi.sum()) * (W @ psi)
