"""P2's human interaction term H of the DMP, P2 (10)-(11), learned by LWPR over the phase.

LWPR learns the force-level correction Δ(x) = f_corrected − f_nominal, "the difference between
the corrected contact force and the nominal force skill". H enters the transformation system
τ v̇ = α_z(β_z(g − p) − v) + F(x) + H, τ ṗ = v at the acceleration level, as

    H = τ²Δ̈ + α_zτΔ̇ + α_zβ_zΔ,   Δ̇ = Δ'ẋ,  Δ̈ = Δ''ẋ² + Δ'ẍ,  ẋ = −α_x x/τ,  ẍ = α_x² x/τ²

so that the DMP's output is the nominal one plus Δ̂(x(t)) (from a start offset by Δ̂(1)); the
derivatives Δ', Δ'' come analytically from the model.
"""

from __future__ import annotations

import numpy as np

from common.jit import kernel
from student_station.correction.lwpr import LWPR1D, lwpr_derivatives


class HumanCoupling:
    """H(·) of P2 (10) with the γ gate of P2 (11) around an :class:`LWPR1D` of Δ(x)."""

    def __init__(self, model: LWPR1D | None = None) -> None:
        self.model = model if model is not None else LWPR1D.on_phase()
        self._out = np.zeros(3)

    def delta(self, x: float) -> float:
        """The force-level correction Δ̂(x) (the units of the target, N for a force DoF)."""
        return self.model.predict(x)

    def h(self, x: float, tau_s: float, alpha_x: float, alpha_z: float, beta_z: float) -> float:
        """H = τ²Δ̈ + α_zτΔ̇ + α_zβ_zΔ at phase ``x`` for a DMP of time scale ``tau_s`` (s),
        P2 (10)."""
        if not tau_s > 0.0:
            raise ValueError(f"tau_s must be > 0 s, got {tau_s}")
        m = self.model
        return coupling_h(x, tau_s, alpha_x, alpha_z, beta_z, m.c, m.h, m.beta, self._out)

    def term(
        self,
        x: float,
        tau_s: float,
        alpha_x: float,
        alpha_z: float,
        beta_z: float,
        gamma: int,
        baked: bool,
    ) -> float:
        """P2 (11): H while the operator corrects (γ = 1) or the skill carries H baked, else 0."""
        if gamma != 1 and not baked:
            _check_gamma(gamma)
            return 0.0
        return self.h(x, tau_s, alpha_x, alpha_z, beta_z)

    @staticmethod
    def target(f_measured: float, f_nominal: float) -> float:
        """Δ's training target: the corrected (measured) minus the nominal force."""
        return f_measured - f_nominal

    def train(self, x: float, f_measured: float, f_nominal: float, gamma: int) -> int:
        """Take the sample Δ = f_measured − f_nominal at phase ``x`` while γ = 1 (P2 (11));
        returns how many receptive fields took it (0 with γ = 0)."""
        if gamma != 1:
            _check_gamma(gamma)
            return 0
        return self.model.update(x, f_measured - f_nominal)


def _check_gamma(gamma: int) -> None:
    if gamma != 0:
        raise ValueError(f"gamma must be 0 (autonomous) or 1 (correction), got {gamma!r}")


@kernel("f8(f8, f8, f8, f8, f8, f8[::1], f8[::1], f8[:, ::1], f8[::1])")
def coupling_h(x, tau, alpha_x, alpha_z, beta_z, c, h, beta, out):
    """H = τ²(Δ''ẋ² + Δ'ẍ) + α_zτΔ'ẋ + α_zβ_zΔ with ẋ = −α_x x/τ, ẍ = α_x² x/τ² (P2 (9), (10))."""
    lwpr_derivatives(x, c, h, beta, out)
    xd = -alpha_x * x / tau
    xdd = alpha_x * alpha_x * x / (tau * tau)
    d0, d1, d2 = out[0], out[1], out[2]
    return tau * tau * (d2 * xd * xd + d1 * xdd) + alpha_z * tau * d1 * xd + alpha_z * beta_z * d0
