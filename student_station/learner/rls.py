"""Locally weighted recursive least squares per basis function (P1 (13)-(15)).

P1 (14) reduces per basis to P ← P / (λ + ψ P): it does not depend on the data, so one P per
basis serves every dimension of a group (SPEC §12). Learning is gated by (1 − η): at η = 1
neither the weights nor P move.
"""

from __future__ import annotations

import numpy as np


class LocalRLS:
    """Weights W (n, N); ``group[i]`` picks the P row (and forgetting factor) of dimension i."""

    def __init__(self, n_basis: int, group: np.ndarray, p0: float) -> None:
        self.group = np.asarray(group, dtype=int)
        n_groups = int(self.group.max()) + 1
        self.W = np.zeros((len(self.group), n_basis))
        self.P = np.full((n_groups, n_basis), p0)
        self.p0 = p0

    def update(self, psi: np.ndarray, target: np.ndarray, lam: np.ndarray, gate: float) -> None:
        """One sample: regressor weights ``psi`` (N,), ``target`` (n,), forgetting ``lam`` per
        group, learning gate (1 − η)."""
        if gate <= 0.0:
            return
        lam_eff = 1.0 - gate * (1.0 - lam)
        P = self.P / (lam_eff[:, None] + gate * psi[None, :] * self.P)  # (14)
        np.minimum(P, self.p0, out=self.P)  # no wind-up of bases the phase does not visit
        gain = psi[None, :] * self.P[self.group]
        self.W += gate * gain * (target[:, None] - self.W)  # (13), (15)
