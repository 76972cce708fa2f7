"""Chained discrete DMPs, P2 (12)-(13): approach → strokes → retreat.

Each segment is a :class:`DiscreteDMP` that starts where the previous one ended, with its
position and velocity, P2 (12): p_ne = p_pr, ṗ_ne = ṗ_pr. The velocity carried over is ṗ, so the
motion stays C¹ when τ_s changes between segments (the DMP's v = τ_s ṗ is rescaled). A segment
ends when x < x_end or t ≥ t_end_ratio · τ_s (DMPConfig); what it has not reached of its goal is
carried into the next by (12). Orientation is not a DMP dimension here: the tool keeps one
orientation throughout, so (13), q_ne = q_pr and ω_ne = ω_pr = 0, holds trivially.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from student_station.dmp.config import DMPConfig
from student_station.dmp.dmp import DiscreteDMP


class Segment(NamedTuple):
    """One DMP of a sequence."""

    weights: np.ndarray  # (D, N)
    goal: np.ndarray  # (D,) p_g
    tau_s: float  # s
    scaled: tuple[bool, ...]  # (D,) F scaled by p_g − p₀ per dimension


def strokes(
    weights: np.ndarray,
    scaled: Sequence[bool],
    tau_s: float,
    ends: tuple[np.ndarray, np.ndarray],
    k: int,
) -> list[Segment]:
    """k stroke segments of one DMP whose goals alternate ends[1], ends[0], ends[1], …: the
    reverse stroke is the same DMP with p₀ and p_g swapped."""
    if k < 1:
        raise ValueError(f"k (strokes) must be >= 1, got {k}")
    goals = [np.asarray(ends[(i + 1) % 2], dtype=float) for i in range(k)]
    return [Segment(np.asarray(weights), g, float(tau_s), tuple(scaled)) for g in goals]


class StrokeSequence:
    """The segments, played one after another from (p₀, ṗ₀)."""

    def __init__(self, cfg: DMPConfig, segments: Sequence[Segment], p0, v0=None) -> None:
        if not segments:
            raise ValueError("segments must hold at least one Segment, got none")
        self.segments = list(segments)
        self.dmps = [DiscreteDMP(cfg, s.weights, s.scaled) for s in self.segments]
        if len({d.n_dims for d in self.dmps}) != 1:
            raise ValueError(f"segments must share D, got {[d.n_dims for d in self.dmps]}")
        self.reset(p0, v0)

    def reset(self, p0, v0=None) -> None:
        """Start the first segment at p₀ with ṗ₀ = v0 (None: at rest)."""
        first = self.segments[0]
        self.index = 0
        self.dmp = self.dmps[0]
        self.dmp.reset(p0, np.zeros(self.dmp.n_dims) if v0 is None else v0, first.goal, first.tau_s)

    @property
    def done(self) -> bool:
        """The last segment has ended (further steps keep settling it on its goal)."""
        return self.index == len(self.dmps) - 1 and self.dmp.done

    def step(
        self, dt: float, coupling: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
        """Advance by dt (s): (p, ṗ, p̈, index of the segment that made them, its phase x).

        When the segment ends, the next one starts from its (p, ṗ), P2 (12); the arrays
        returned belong to the segment and are overwritten by its next step.
        """
        dmp, index = self.dmp, self.index
        p, pd, pdd = dmp.step(dt, coupling)
        x = dmp.x
        if dmp.done and index + 1 < len(self.dmps):
            nxt = self.segments[index + 1]
            self.index = index + 1
            self.dmp = self.dmps[self.index]
            self.dmp.reset(p, pd, nxt.goal, nxt.tau_s)
        return p, pd, pdd, index, x
