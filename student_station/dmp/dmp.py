"""The discrete DMP over D dimensions, P2 (6), (7), (10), stepped by semi-implicit Euler.

Per dimension d, with v = τ_s ṗ:

    τ_s v̇ = α_z (β_z (p_g − p) − v) + F_d(x) s_d + H_d,    τ_s ṗ = v

F_d(x) = Σψ_i w_di / Σψ_i · x, and s_d = p_g − p₀ on a ``scaled`` dimension as in P2 (7), 1 on
the others: (7)'s factor vanishes where p_g = p₀ (a force held at −5 N, an idle axis), which would
erase the learned shape there. H is the coupling term of (10), at the level of F (τ_s² p̈).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from common.jit import kernel
from student_station.dmp.basis import activations_into, centres_and_widths
from student_station.dmp.canonical import phase_step
from student_station.dmp.config import DMPConfig


@kernel("f8(f8[:, ::1], f8[:, ::1], f8[:, ::1], in1, f8, f8, f8, f8, f8, f8)")
def dmp_step(S, W, B, H, x, tau_s, alpha_z, beta_z, alpha_x, dt):
    """One semi-implicit Euler step of P2 (10) in place (p̈ from (p, ṗ, x), then ṗ, then p);
    returns x(t + dt) of (9), exact. S = [p, ṗ, p̈, p_g, s] (5, D), B = [c, h, ψ] (3, N)."""
    total = activations_into(x, B[0], B[1], B[2])
    scale = x / total if total > 0.0 else 0.0
    inv_tau2 = 1.0 / (tau_s * tau_s)
    for d in range(S.shape[1]):
        acc = 0.0
        for i in range(B.shape[1]):
            acc += W[d, i] * B[2, i]
        f = acc * scale * S[4, d]
        S[2, d] = (alpha_z * (beta_z * (S[3, d] - S[0, d]) - tau_s * S[1, d]) + f + H[d]) * inv_tau2
        S[1, d] += dt * S[2, d]
        S[0, d] += dt * S[1, d]
    return phase_step(x, alpha_x, tau_s, dt)


def _vector(name: str, value, n: int) -> np.ndarray:
    out = np.array(value, dtype=float, ndmin=1)
    if out.shape != (n,) or not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be {n} finite numbers, got {value!r}")
    return out


class DiscreteDMP:
    """A discrete DMP with weights (D, N) and a ``scaled`` flag per dimension.

    ``step`` returns the DMP's own arrays (p, ṗ, p̈), overwritten by the next step: copy them
    before keeping them.
    """

    def __init__(self, cfg: DMPConfig, weights: np.ndarray, scaled: Sequence[bool]) -> None:
        W = np.array(weights, dtype=float, ndmin=2, order="C")
        if W.ndim != 2 or W.shape[1] != cfg.n_basis or not np.all(np.isfinite(W)):
            raise ValueError(
                f"weights must be finite, of shape (D, {cfg.n_basis}), got shape {W.shape}"
            )
        n_dims = W.shape[0]
        if len(scaled) != n_dims or not all(isinstance(b, bool | np.bool_) for b in scaled):
            raise ValueError(f"scaled must be {n_dims} booleans, got {scaled!r}")
        self.cfg = cfg
        self.weights = W
        self.scaled = tuple(bool(b) for b in scaled)
        self._basis = np.empty((3, cfg.n_basis))  # c, h and the scratch ψ of the kernel
        self._basis[0], self._basis[1] = centres_and_widths(cfg)
        # p, ṗ, p̈, p_g and the factor of F per dimension (p_g − p₀ or 1), as views of one array
        self._state = np.zeros((5, n_dims))
        self.p, self.pd, self.pdd, self.goal, self.s = self._state
        self.p0 = np.zeros(n_dims)
        self._mask = np.array(self.scaled)
        self._zero = np.zeros(n_dims)
        self._params = (cfg.alpha_z, cfg.beta_z, cfg.alpha_x)
        self._x_end = cfg.x_end
        self.tau_s = 1.0
        self._t_end_s = cfg.t_end_ratio
        self.x = 1.0
        self.t_s = 0.0
        self._ready = False

    @property
    def n_dims(self) -> int:
        return self.p.shape[0]

    def reset(self, p0, v0, goal, tau_s: float) -> None:
        """Start at p₀ with velocity ṗ(0) = v0 (units/s, so v(0) = τ_s v0) towards p_g = goal,
        duration scale τ_s (s); x = 1."""
        n = self.n_dims
        if not (math.isfinite(tau_s) and tau_s > 0.0):
            raise ValueError(f"tau_s must be a finite number > 0 s, got {tau_s}")
        self.p0[:] = _vector("p0", p0, n)
        self.p[:] = self.p0
        self.pd[:] = _vector("v0", v0, n)
        self.goal[:] = _vector("goal", goal, n)
        self.pdd[:] = 0.0
        self.s[:] = np.where(self._mask, self.goal - self.p0, 1.0)
        self.tau_s = float(tau_s)
        self._t_end_s = self.cfg.t_end_ratio * self.tau_s
        self.x = 1.0
        self.t_s = 0.0
        self._ready = True

    def step(
        self, dt: float, coupling: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by dt (s) with the coupling H (D,) of P2 (10) (None: 0); (p, ṗ, p̈)."""
        if not self._ready:
            raise RuntimeError("DiscreteDMP.step before reset")
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        H = self._zero if coupling is None else coupling
        if H.shape != self._zero.shape:
            raise ValueError(f"coupling must have shape ({self.n_dims},), got {H.shape}")
        alpha_z, beta_z, alpha_x = self._params
        self.x = dmp_step(
            self._state, self.weights, self._basis, H, self.x, self.tau_s, alpha_z, beta_z,
            alpha_x, dt,
        )  # fmt: skip
        self.t_s += dt
        return self.p, self.pd, self.pdd

    @property
    def done(self) -> bool:
        """x < x_end or t ≥ t_end_ratio · τ_s: the movement has ended (P2 (12) may chain)."""
        return self.x < self._x_end or self.t_s >= self._t_end_s

    def rollout(self, steps: int, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``steps`` steps from the current state without coupling: p, ṗ, p̈, each (steps, D)."""
        out = np.empty((3, steps, self.n_dims))
        for k in range(steps):
            p, pd, pdd = self.step(dt)
            out[0, k], out[1, k], out[2, k] = p, pd, pdd
        return out[0], out[1], out[2]
