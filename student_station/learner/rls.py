"""Locally weighted recursive least squares per basis function (P1 (13)-(15)).

P1 (14) reduces per basis to P ← P / (λ + ψ P): it does not depend on the data, so one P per
basis serves every dimension of a group. Learning is gated by (1 − η): at η = 1 neither the
weights nor P move.
"""

from __future__ import annotations

import numpy as np

from common.jit import kernel


class LocalRLS:
    """Weights W (n, N); ``group[i]`` picks the P row (and forgetting factor) of dimension i."""

    def __init__(self, n_basis: int, group: np.ndarray, p0: float) -> None:
        self.group = np.asarray(group, dtype=np.int64)
        n_groups = int(self.group.max()) + 1
        self.W = np.zeros((len(self.group), n_basis))
        self.P = np.full((n_groups, n_basis), p0)
        self.p0 = p0

    def update(self, psi: np.ndarray, target: np.ndarray, lam: np.ndarray, gate: float) -> None:
        """One sample: regressor weights ``psi`` (N,), ``target`` (n,), forgetting ``lam`` per
        group, learning gate (1 − η)."""
        rls_update(self.W, self.P, self.group, psi, target, lam, gate, self.p0)


@kernel("void(f8[:, ::1], f8[:, ::1], i8[::1], f8[::1], f8[::1], f8[::1], f8, f8)")
def rls_update(W, P, group, psi, target, lam, gate, p0):
    """P1 (13)-(15) for every basis i: P_i ← min(P_i / (λ' + g ψ_i P_i), p0) with the gated
    forgetting λ' = 1 − g (1 − λ), then w_i ← w_i + g ψ_i P_i (target − w_i)."""
    if gate <= 0.0:
        return
    for k in range(P.shape[0]):
        lam_eff = 1.0 - gate * (1.0 - lam[k])
        for i in range(P.shape[1]):
            # (14); the cap stops wind-up of bases the phase does not visit
            P[k, i] = min(P[k, i] / (lam_eff + gate * psi[i] * P[k, i]), p0)
    for d in range(W.shape[0]):
        Pd = P[group[d]]
        for i in range(W.shape[1]):
            W[d, i] += gate * psi[i] * Pd[i] * (target[d] - W[d, i])  # (13), (15)
