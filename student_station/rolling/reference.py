"""Where the rolling tool should be and how hard it should press, over the roll.

A reference source answers, ``t`` seconds into the roll: the tool's position, velocity and
acceleration (3,) and the force f_d (3,) it presses with (the tool's force on the dough:
pressing down is −z), the stroke it is in and its phase in [0, 1), and whether it is done.
:class:`StrokeReference` is the hand-written one (minimum-jerk strokes, a force given over
each stroke's phase); learned skills play through :class:`~student_station.rolling.skill`.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

import numpy as np

from common.strokes import stroke_at


class RollRef(NamedTuple):
    x: np.ndarray  # (3,) m
    xd: np.ndarray  # (3,) m/s
    xdd: np.ndarray  # (3,) m/s²
    f: np.ndarray  # (3,) N, the tool's force on the dough
    stroke: int
    phase: float
    done: bool


class ReferenceSource(Protocol):
    def start(self) -> np.ndarray:
        """The first stroke's start (3,): where the tool lands."""

    def at(self, t: float) -> RollRef:
        """The reference ``t`` s into the roll."""


class StrokeReference:
    """Minimum-jerk strokes along y between ``center[1] ± amplitude`` at height ``z`` (the
    pin's axis on the dough's top), x held at ``center[0]``, pressing with
    ``fz(phase)`` (N, negative down) over each stroke's phase."""

    def __init__(self, center, z: float, amplitude: float, duration: float, strokes: int, fz):
        self.center = (float(center[0]), float(center[1]))
        self.z, self.amplitude, self.duration, self.strokes = z, amplitude, duration, strokes
        self.fz = fz if callable(fz) else (lambda _phase, f=float(fz): f)
        self._x, self._xd, self._xdd, self._f = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)

    def start(self) -> np.ndarray:
        return np.array([self.center[0], self.center[1] - self.amplitude, self.z])

    def at(self, t: float) -> RollRef:
        p = stroke_at(t, self.center[1], self.amplitude, self.duration, self.strokes)
        self._x[:] = self.center[0], p.y, self.z
        self._xd[1], self._xdd[1] = p.yd, p.ydd
        done = p.index >= self.strokes
        self._f[2] = self.fz(p.phase) if not done else self.fz(0.0)
        return RollRef(self._x, self._xd, self._xdd, self._f, p.index, p.phase, done)


def fourier(mean: float, cos=(), sin=()):
    """fz(phase) = mean + Σ cos[k] cos(2π(k+1)·phase) + sin[k] sin(2π(k+1)·phase)."""

    def fz(phase: float) -> float:
        value = mean
        for k, a in enumerate(cos):
            value += a * math.cos(2.0 * math.pi * (k + 1) * phase)
        for k, b in enumerate(sin):
            value += b * math.sin(2.0 * math.pi * (k + 1) * phase)
        return value

    return fz
