"""Synthetic periodic demonstrations with known answers, for the learner tests."""

from __future__ import annotations

import numpy as np

CENTRE = np.array([0.45, 0.0, 0.20])

# shape name -> (x, y) offsets and fz as functions of the phase θ (m, N)
SHAPES = {
    "circle": lambda th: (0.08 * np.cos(th), -0.08 * np.sin(th), -12.0 + 6.0 * np.cos(th)),
    "line": lambda th: (0.0 * th, 0.08 * np.sin(th), -10.0 - 6.0 * np.cos(th)),  # x idle
    "eight_y": lambda th: (0.04 * np.sin(2 * th), 0.09 * np.sin(th), -6.0 + 2.0 * np.cos(th)),
    "eight_x": lambda th: (0.09 * np.sin(th), 0.04 * np.sin(2 * th), -16.0 + 4.0 * np.cos(th)),
    "two_harmonics": lambda th: (
        0.06 * np.cos(th) + 0.015 * np.sin(2 * th),
        0.05 * np.sin(th) + 0.0125 * np.cos(3 * th),
        -8.0 + 3.0 * np.cos(th) + 0.75 * np.sin(2 * th),
    ),
}


def clean(shape: str, omega: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free position (n, 3) and force (n, 3) of a shape at frequency ``omega``."""
    x, y, fz = SHAPES[shape](omega * t)
    zero = np.zeros_like(t)
    return CENTRE + np.column_stack((x, y, zero)), np.column_stack((zero, zero, fz))


def demonstration(shape, omega, seconds, rng, noise_m=0.0005, noise_n=0.4, dt=0.001):
    t = np.arange(0.0, seconds, dt)
    x, f = clean(shape, omega, t)
    return t, x + rng.normal(0.0, noise_m, x.shape), f + rng.normal(0.0, noise_n, f.shape)


def amplitude(shape: str) -> float:
    th = np.linspace(0.0, 2 * np.pi, 2001)
    x, y, _ = SHAPES[shape](th)
    return float(max(np.abs(x).max(), np.abs(y).max()))


def force_range(shape: str) -> float:
    th = np.linspace(0.0, 2 * np.pi, 2001)
    return float(np.ptp(SHAPES[shape](th)[2]))
