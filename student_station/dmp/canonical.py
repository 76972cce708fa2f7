"""The canonical system of the discrete DMP, P2 (9): τ_s ẋ = −α_x x, x(0) = 1."""

from __future__ import annotations

import math

import numpy as np

from common.jit import kernel


@kernel("f8(f8, f8, f8, f8)")
def phase_step(x, alpha_x, tau_s, dt):
    """x(t + dt) from x(t), exactly: (9) is linear, so one step multiplies by e^(−α_x dt/τ_s)."""
    return x * math.exp(-alpha_x * dt / tau_s)


def phase(t_s: np.ndarray | float, tau_s: float, alpha_x: float) -> np.ndarray | float:
    """x(t) = e^(−α_x t/τ_s), the closed form of (9) with x(0) = 1."""
    return np.exp(-alpha_x * np.asarray(t_s, dtype=float) / tau_s)


class Canonical:
    """The phase x of P2 (9), stepped exactly by the given dt."""

    def __init__(self, alpha_x: float) -> None:
        if not (math.isfinite(alpha_x) and alpha_x > 0.0):
            raise ValueError(f"alpha_x must be a finite number > 0, got {alpha_x}")
        self.alpha_x = alpha_x
        self.tau_s = 1.0
        self.x = 1.0
        self.t_s = 0.0

    def reset(self, tau_s: float) -> None:
        """x = 1 at t = 0 for a movement of duration scale τ_s (s)."""
        if not (math.isfinite(tau_s) and tau_s > 0.0):
            raise ValueError(f"tau_s must be a finite number > 0 s, got {tau_s}")
        self.tau_s = tau_s
        self.x = 1.0
        self.t_s = 0.0

    def step(self, dt: float) -> float:
        """Advance by dt (s) and return the new x."""
        self.x = phase_step(self.x, self.alpha_x, self.tau_s, dt)
        self.t_s += dt
        return self.x

    def at(self, t_s: np.ndarray | float) -> np.ndarray | float:
        """x at time t_s (s) since the reset, closed form."""
        return phase(t_s, self.tau_s, self.alpha_x)
