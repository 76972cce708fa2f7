"""Parameters of the discrete DMP, P2 (6)-(9)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DMPConfig:
    """Transformation system (6), basis (8) and canonical system (9) of a discrete DMP."""

    # α_z of (6); β_z = α_z/4 follows (P2: α_z = 4β_z, critical damping). 25 is the common
    # choice of Ijspeert et al. (P2 ref [25]).
    alpha_z: float = 25.0
    n_basis: int = 50  # N Gaussians of (8)
    # ψ_i at the next centre c_{i+1}: sets the widths h_i from the spacing of the centres
    overlap: float = 0.5
    # α_x of (9): −ln(0.01) makes x(τ_s) = 0.01, so the stroke's last centre sits at t = τ_s
    alpha_x: float = -math.log(0.01)
    # A DMP has ended once x < x_end or t ≥ t_end_ratio · τ_s (P2 (12) then starts the next).
    x_end: float = 0.01
    t_end_ratio: float = 1.2

    def __post_init__(self) -> None:
        if not (math.isfinite(self.alpha_z) and 0.0 < self.alpha_z <= 1000.0):
            raise ValueError(f"alpha_z must be in (0, 1000], got {self.alpha_z}")
        if not (isinstance(self.n_basis, int) and 2 <= self.n_basis <= 1000):
            raise ValueError(f"n_basis (N) must be an integer in [2, 1000], got {self.n_basis}")
        if not (math.isfinite(self.overlap) and 0.0 < self.overlap < 1.0):
            raise ValueError(f"overlap must be in (0, 1), got {self.overlap}")
        if not (math.isfinite(self.alpha_x) and 0.0 < self.alpha_x <= 50.0):
            raise ValueError(f"alpha_x must be in (0, 50], got {self.alpha_x}")
        if not (math.isfinite(self.x_end) and 0.0 < self.x_end < 1.0):
            raise ValueError(f"x_end must be in (0, 1), got {self.x_end}")
        if not (math.isfinite(self.t_end_ratio) and 1.0 <= self.t_end_ratio <= 10.0):
            raise ValueError(f"t_end_ratio must be in [1, 10], got {self.t_end_ratio}")

    @property
    def beta_z(self) -> float:
        """β_z = α_z/4, P2 (6)."""
        return self.alpha_z / 4.0
