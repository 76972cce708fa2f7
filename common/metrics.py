"""Figures of merit shared by the reports: RMSE after the best time shift."""

from __future__ import annotations

import numpy as np


def shifted_rmse(reference: np.ndarray, signal: np.ndarray, max_shift: int) -> tuple[float, int]:
    """Smallest RMSE (Euclidean over columns) between ``reference`` and ``signal`` shifted by
    −max_shift … +max_shift samples, and that shift. Both (n,) or (n, d), same length; the
    compared window is the middle n − 2·max_shift samples of ``reference``."""
    a = np.asarray(reference, dtype=float)
    b = np.asarray(signal, dtype=float)
    if a.ndim == 1:
        a, b = a[:, None], b[:, None]
    n = len(a)
    if len(b) != n or n <= 2 * max_shift:
        raise ValueError(f"need two series of equal length > 2·max_shift, got {n}, {len(b)}")
    core = a[max_shift : n - max_shift]
    best, best_k = np.inf, 0
    for k in range(-max_shift, max_shift + 1):
        d = core - b[max_shift + k : n - max_shift + k]
        m = float(np.mean(np.sum(d * d, axis=1)))
        if m < best:
            best, best_k = m, k
    return float(np.sqrt(best)), best_k
