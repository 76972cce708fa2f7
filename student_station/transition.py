"""The transition between two controllers, P2 (20): u = (1 − β) u₁ + β u₂, β = t/T.

It interpolates the two controllers' *commands* (task forces), never their gains or selection
matrices: both controllers run through the window, each on its own state, and the blend moves
the command from one to the other in T. T = 0 is an instantaneous switch at the start time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TransitionConfig:
    """The transition window T of P2 (20)."""

    # s: a quarter second spreads the jump between an impedance's and a force controller's
    # commands on a stiff contact (≈ 8-12 N) over 250 ticks (``tests/test_transition.py``)
    t_s: float = 0.25

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t_s) and 0.0 <= self.t_s <= 10.0):
            raise ValueError(f"t_s must be in [0, 10] s, got {self.t_s}")


class ControllerTransition:
    """β(t) and the blended command of P2 (20) over a window of ``cfg.t_s`` from ``start``."""

    def __init__(self, cfg: TransitionConfig) -> None:
        self.cfg = cfg
        self.t0: float | None = None  # start of the window (s), None before ``start``

    def start(self, t0: float) -> None:
        """Open the window at time ``t0`` (s): β = 0 there, 1 from t0 + T on."""
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be a finite time in s, got {t0}")
        self.t0 = t0

    def beta(self, t: float) -> float:
        """β = (t − t0)/T clipped to [0, 1], P2 (20); T = 0 gives 1 from t0 on."""
        if self.t0 is None:
            raise ValueError("beta: the transition has not been started (call start(t0) first)")
        elapsed = t - self.t0
        if self.cfg.t_s == 0.0:
            return 1.0 if elapsed >= 0.0 else 0.0
        return min(max(elapsed / self.cfg.t_s, 0.0), 1.0)

    def blend(
        self, u1: np.ndarray, u2: np.ndarray, t: float, out: np.ndarray | None = None
    ) -> np.ndarray:
        """u = (1 − β) u₁ + β u₂ at time t, P2 (20); into ``out`` if given."""
        b = self.beta(t)
        if out is None:
            out = np.empty(np.shape(u1))
        np.multiply(u1, 1.0 - b, out=out)
        out += b * np.asarray(u2)
        return out

    def done(self, t: float) -> bool:
        """Whether the window is over at time t (β = 1)."""
        return self.beta(t) >= 1.0
