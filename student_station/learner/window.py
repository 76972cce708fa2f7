"""Sliding means over each dimension's own last period, O(1) per tick (ring buffers of running
sums). A whole-period boxcar nulls the ripple at every harmonic of that period."""

from __future__ import annotations

import numpy as np

from common.jit import kernel


class PeriodMean:
    """Mean of the last ``window[i]`` samples of each column of a stream of (n,) vectors."""

    def __init__(self, n: int, max_window: int) -> None:
        self.L = max_window + 1
        self.cum = np.zeros((n, self.L))  # running sums; column i holds the sum up to sample i
        self.i = 0
        self.count = 0

    def step(self, value: np.ndarray, window: np.ndarray) -> np.ndarray:
        out = np.empty(len(value))
        self.i = period_mean_step(
            self.cum,
            self.i,
            self.count,
            np.asarray(value, dtype=float),
            np.asarray(window, dtype=float),
            out,
        )
        self.count += 1
        return out


@kernel("i8(f8[:, ::1], i8, i8, f8[::1], f8[::1], f8[::1])")
def period_mean_step(cum, i, count, value, window, out):
    """Push ``value`` into the ring ``cum`` (at ``i``, after ``count`` samples) and write the
    mean of each row's last ``window`` samples into ``out``; returns the new ring index."""
    n, L = cum.shape
    j = (i + 1) % L
    for r in range(n):
        cum[r, j] = cum[r, i] + value[r]
    for r in range(n):
        w = min(min(int(window[r]), L - 1), count + 1)
        out[r] = (cum[r, j] - cum[r, (j - w) % L]) / w
    return j
