"""The periodic DMP transformation system, P1 (9)."""

from __future__ import annotations

import numpy as np

from student_station.learner.config import DMPConfig


def dmp_acceleration(
    x: np.ndarray, xd: np.ndarray, g: np.ndarray, gamma: np.ndarray, Omega: float, cfg: DMPConfig
) -> np.ndarray:
    """ẍ = Ω² (α_x (β_x (x_g − x) − ẋ/Ω) + γ_m(s)), P1 (9)."""
    return Omega * Omega * (cfg.alpha_x * (cfg.beta_x * (g - x) - xd / Omega) + gamma)


def dmp_target(
    x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, g: np.ndarray, Omega: float, cfg: DMPConfig
) -> np.ndarray:
    """γ_d that makes (9) reproduce (x, ẋ, ẍ): P1 (16) with ẋ/Ω, which does invert (9)."""
    return xdd / (Omega * Omega) - cfg.alpha_x * (cfg.beta_x * (g - x) - xd / Omega)
