"""Gaussian basis functions on the discrete phase and the forcing term, P2 (7)-(8)."""

from __future__ import annotations

import math

import numpy as np

from common.jit import kernel
from student_station.dmp.config import DMPConfig


def centres_and_widths(cfg: DMPConfig) -> tuple[np.ndarray, np.ndarray]:
    """c_i = e^(−α_x i/(N−1)), evenly spaced in time over [0, τ_s] through (9), and
    h_i = −ln(overlap)/(c_{i+1} − c_i)², so that ψ_i(c_{i+1}) = overlap; the last width
    repeats the one before (the widths rule of dfki-ric movement_primitives)."""
    n = cfg.n_basis
    c = np.exp(-cfg.alpha_x * np.arange(n) / (n - 1))
    h = np.empty(n)
    h[:-1] = -math.log(cfg.overlap) / np.diff(c) ** 2
    h[-1] = h[-2]
    return c, h


class DiscreteBasis:
    """ψ_i(x) = exp(−h_i (x − c_i)²), P2 (8), and F(x) = Σψ_i w_i / Σψ_i · x, P2 (7)
    without the (p_g − p₀) factor (the DMP applies it per dimension)."""

    def __init__(self, cfg: DMPConfig) -> None:
        self.n = cfg.n_basis
        self.c, self.h = centres_and_widths(cfg)

    def activations(self, x: np.ndarray | float) -> np.ndarray:
        """ψ (…, N) at the phase(s) x (…)."""
        x = np.asarray(x, dtype=float)
        return np.exp(-self.h * (x[..., None] - self.c) ** 2)

    def forcing(self, x: np.ndarray | float, w: np.ndarray) -> np.ndarray:
        """Σψ_i w_i / Σψ_i · x for weights w (D, N): (D,) at a scalar x, (T, D) at x (T,)."""
        x = np.asarray(x, dtype=float)
        psi = self.activations(x)
        return (psi @ np.asarray(w, dtype=float).T) / psi.sum(axis=-1)[..., None] * x[..., None]


@kernel("f8(f8, f8[::1], f8[::1], f8[::1])")
def activations_into(x, c, h, psi):
    """ψ_i(x) of P2 (8) into ``psi``; returns Σψ_i."""
    total = 0.0
    for i in range(c.shape[0]):
        d = x - c[i]
        psi[i] = math.exp(-h[i] * d * d)
        total += psi[i]
    return total
