"""Student robot control laws in task space (P1 (4)-(8)), pure numpy.

Each function returns a translational task force (N, base frame) for :mod:`common.robot`.
"""

from __future__ import annotations

import numpy as np

from common.task_control import Gains


def teleop_force(
    x_d: np.ndarray, xd_d: np.ndarray, f_d: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains
) -> np.ndarray:
    """u_t,s: track the teacher by position and force, P1 (8)."""
    return g.k_n_m * (x_d - x) + g.d_n_s_m * (xd_d - xd) + f_d


def impedance_force(
    x_ref: np.ndarray,
    xd_ref: np.ndarray,
    xdd_ref: np.ndarray,
    f_ref: np.ndarray,
    x: np.ndarray,
    xd: np.ndarray,
    Lambda: np.ndarray,
    mu_xd_ref: np.ndarray,
    g: Gains,
) -> np.ndarray:
    """u_ufic,s = u_m,s + u_f,s with the force part as a pure feed-forward, P1 (5)-(6).

    ``mu_xd_ref`` stands for the task-space Coriolis term C_c ẋ_ref: with the joint-space
    Coriolis compensation of :func:`common.task_control.task_torque` it is −Λ J̇q̇. The force PID
    of P1 (7) and its energy tank come with the autonomy issue; here f_ref is fed forward.
    """
    return Lambda @ xdd_ref + mu_xd_ref + g.k_n_m * (x_ref - x) + g.d_n_s_m * (xd_ref - xd) + f_ref


def hold_force(x_hold: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains) -> np.ndarray:
    """Safe state: compliant hold of a pose, no force feed-forward."""
    return g.k_n_m * (x_hold - x) - g.d_n_s_m * xd


def blend(eta: float, u_ufic: np.ndarray, u_t: np.ndarray) -> np.ndarray:
    """u_s = η u_ufic,s + (1 − η) u_t,s, P1 (4)."""
    return eta * u_ufic + (1.0 - eta) * u_t
