"""Sliding means over each dimension's own last period, O(1) per tick (ring buffers of running
sums). A whole-period boxcar nulls the ripple at every harmonic of that period."""

from __future__ import annotations

import numpy as np


class PeriodMean:
    """Mean of the last ``window[i]`` samples of each column of a stream of (n,) vectors."""

    def __init__(self, n: int, max_window: int) -> None:
        self.L = max_window + 1
        self.cum = np.zeros((n, self.L))  # running sums; column i holds the sum up to sample i
        self.rows = np.arange(n)
        self.i = 0
        self.count = 0

    def step(self, value: np.ndarray, window: np.ndarray) -> np.ndarray:
        prev = self.cum[:, self.i]
        self.i = (self.i + 1) % self.L
        self.cum[:, self.i] = prev + value
        self.count += 1
        w = np.minimum(np.minimum(window, self.L - 1), self.count)
        return (self.cum[:, self.i] - self.cum[self.rows, (self.i - w) % self.L]) / w
