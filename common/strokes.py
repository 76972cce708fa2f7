"""Back-and-forth rolling strokes along y: the motion a person rolls dough with (P2 §IV).

Minimum-jerk strokes between the two ends ``center ± amplitude`` (at rest at each end), the
first from −amplitude. Pure: time in, position, velocity and acceleration out. The scripted
operator draws them in demonstrations; tests drive the student with them.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class StrokePoint(NamedTuple):
    y: float  # m
    yd: float  # m/s
    ydd: float  # m/s²
    index: int  # the stroke (0, 1, …), ``strokes`` once they are done
    phase: float  # s ∈ [0, 1) within the stroke


def min_jerk(s: float) -> tuple[float, float, float]:
    """The minimum-jerk blend 10s³ − 15s⁴ + 6s⁵ and its first two derivatives in s."""
    s = min(max(s, 0.0), 1.0)
    return (
        s**3 * (10.0 - 15.0 * s + 6.0 * s * s),
        30.0 * s * s * (1.0 - s) ** 2,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )


def stroke_at(t: float, center: float, amplitude: float, duration: float, strokes: int):
    """The stroke pattern at time ``t`` (s) from the first stroke's start."""
    if not (duration > 0.0 and strokes >= 1):
        raise ValueError(f"strokes need duration > 0 and at least one, got {duration}, {strokes}")
    k = max(int(math.floor(t / duration)), 0)
    if k >= strokes:
        end = center + (amplitude if strokes % 2 == 1 else -amplitude)
        return StrokePoint(end, 0.0, 0.0, strokes, 0.0)
    s = t / duration - k
    sign = 1.0 if k % 2 == 0 else -1.0  # even strokes go from −A to +A
    b, bd, bdd = min_jerk(s)
    span = 2.0 * amplitude * sign
    return StrokePoint(
        center - sign * amplitude + span * b, span * bd / duration,
        span * bdd / duration**2, k, s,
    )  # fmt: skip
