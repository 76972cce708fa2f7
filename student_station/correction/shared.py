"""The operator's correction of the running skill: shared control P2 (21) through the correction
dynamics P2 (22).

The haptic device's output u (here in the corrected DoF's units: N for the normal force) drives
δ̈y + b_c δ̇y + k_c δy = k_c u, and the reference becomes x = x_n + δy on the selected DoF while
the operator corrects (γ = 1). When γ drops to 0 the same dynamics carry δy back to 0 (u = 0),
so the reference never jumps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.jit import kernel


@dataclass(frozen=True)
class CorrectionDynamicsConfig:
    """k_c and b_c of P2 (22) (P2 gives no values). Defaults: ω_c = √k_c = 10 rad/s and
    b_c = 2ω_c, critically damped: a step in u reaches 90% in 3.89/ω_c ≈ 0.39 s, without
    overshoot, about a person's correction time."""

    k_c: float = 100.0  # 1/s²
    b_c: float = 20.0  # 1/s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k_c) and 0.0 < self.k_c <= 1e6):
            raise ValueError(f"k_c must be in (0, 1e6] 1/s², got {self.k_c}")
        if not (math.isfinite(self.b_c) and 0.0 <= self.b_c <= 1e4):
            raise ValueError(f"b_c must be in [0, 1e4] 1/s, got {self.b_c}")


@dataclass(frozen=True)
class SharedControlConfig:
    """Which DoF the operator corrects, P2 (21) ("modified only in the specific DoF"): the
    normal force z by default, the DoF the rolling skill controls in force."""

    axes: tuple[bool, bool, bool] = (False, False, True)
    dynamics: CorrectionDynamicsConfig = field(default_factory=CorrectionDynamicsConfig)

    def __post_init__(self) -> None:
        if len(self.axes) != 3 or not all(isinstance(a, bool) for a in self.axes):
            raise ValueError(f"axes must be three booleans (x, y, z), got {self.axes!r}")


def transition_matrix(k_c: float, b_c: float, dt: float) -> np.ndarray:
    """Φ = exp(A dt) of A = [[0, 1], [−k_c, −b_c]] as [Φ₀₀, Φ₀₁, Φ₁₀, Φ₁₁] (closed form of a 2×2
    exponential: e^{s}(ch I + sh (M − sI)) with M = A dt, s = tr M/2, q² = s² − det M)."""
    s = -0.5 * b_c * dt
    disc = s * s - k_c * dt * dt
    if disc > 0.0:
        q = math.sqrt(disc)
        ch, sh = math.cosh(q), math.sinh(q) / q
    elif disc < 0.0:
        q = math.sqrt(-disc)
        ch, sh = math.cos(q), math.sin(q) / q
    else:
        ch, sh = 1.0, 1.0
    e = math.exp(s)
    return e * np.array([ch - sh * s, sh * dt, -sh * k_c * dt, ch + sh * (-b_c * dt - s)])


class CorrectionDynamics:
    """δ̈y + b_c δ̇y + k_c δy = k_c u per DoF, P2 (22), normalised so that a steady u gives
    δy = u. P2 prints it with u unscaled (… + k_c δy = u), whose steady state is δy = u/k_c;
    the scale belongs to the device's gain. Stepped exactly for u held over each step."""

    def __init__(self, cfg: CorrectionDynamicsConfig | None = None, n: int = 3) -> None:
        self.cfg = cfg if cfg is not None else CorrectionDynamicsConfig()
        self.delta_y = np.zeros(n)  # δy
        self.delta_yd = np.zeros(n)  # δ̇y (per s)
        self._ones = np.ones(n)
        self._dt = -1.0
        self._phi = np.zeros(4)

    def reset(self) -> None:
        """δy = δ̇y = 0."""
        self.delta_y[:] = 0.0
        self.delta_yd[:] = 0.0

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by ``dt`` (s) with ``u`` (n,) held; returns δy (the state's buffer: copy it
        to keep it)."""
        return self._step(u, 1.0, self._ones, dt)

    def _step(self, u: np.ndarray, on: float, mask: np.ndarray, dt: float) -> np.ndarray:
        if dt != self._dt:
            if not (math.isfinite(dt) and dt > 0.0):
                raise ValueError(f"dt must be > 0 s, got {dt}")
            self._phi[:] = transition_matrix(self.cfg.k_c, self.cfg.b_c, dt)
            self._dt = dt
        u = np.asarray(u, dtype=float)
        if u.shape != self.delta_y.shape:
            raise ValueError(f"u must have shape {self.delta_y.shape}, got {u.shape}")
        correction_step(u, on, mask, self._phi, self.delta_y, self.delta_yd)
        return self.delta_y


class SharedControl:
    """x = x_n + δy on the selected DoF, P2 (21), with δy from P2 (22) driven by the device's u
    while γ = 1 and returning to 0 (u = 0) while γ = 0."""

    def __init__(self, cfg: SharedControlConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else SharedControlConfig()
        self.dynamics = CorrectionDynamics(self.cfg.dynamics, 3)
        self._mask = np.array(self.cfg.axes, dtype=float)
        self._x = np.zeros(3)

    @property
    def delta_y(self) -> np.ndarray:
        """The correction δy (3,), zero off the selected DoF."""
        return self.dynamics.delta_y

    def reset(self) -> None:
        self.dynamics.reset()

    def step(self, x_n: np.ndarray, u: np.ndarray, gamma: int, dt: float) -> np.ndarray:
        """The corrected reference x (3,) from the nominal ``x_n`` (3,), the device output ``u``
        (3,) and the correction button γ ∈ {0, 1}; returns a buffer (copy it to keep it)."""
        if gamma != 0 and gamma != 1:
            raise ValueError(f"gamma must be 0 (autonomous) or 1 (correction), got {gamma!r}")
        delta_y = self.dynamics._step(u, float(gamma), self._mask, dt)
        np.add(x_n, delta_y, out=self._x)
        return self._x


@kernel("void(in1, f8, f8[::1], f8[::1], f8[::1], f8[::1])")
def correction_step(u, on, mask, phi, y, v):
    """Exact step of P2 (22) toward the held target r = on·mask·u: [y − r, v] ← Φ [y − r, v]."""
    for i in range(y.shape[0]):
        r = on * mask[i] * u[i]
        e = y[i] - r
        y_next = r + phi[0] * e + phi[1] * v[i]
        v[i] = phi[2] * e + phi[3] * v[i]
        y[i] = y_next
