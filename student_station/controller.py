"""Student robot control laws in task space (P1 (4)-(8)), pure numpy.

Each function returns a translational task force (N, base frame) for :mod:`common.robot`.
"""

from __future__ import annotations

import numpy as np

from common.task_control import Gains


def teleop_force(
    x_d: np.ndarray, xd_d: np.ndarray, f_d: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains
) -> np.ndarray:
    """u_t,s: track the teacher by position and force, P1 (8). No inertial feed-forward: f_d,
    the operator's force on an identical (identically shaped) robot, already carries it; adding
    Λ ẍ_t counted it twice (x-y tracking 0.12 → 2.8 mm)."""
    return g.k_n_m * (x_d - x) + g.d_n_s_m * (xd_d - xd) + f_d


def impedance_force(
    x_ref: np.ndarray, xd_ref: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains
) -> np.ndarray:
    """u_m,s of P1 (6) without its feed-forward M_c ẍ_ref + C_c ẋ_ref, which the station adds
    (:func:`common.task_control.inertial_wrench`, blended with the teacher's); the force part
    u_f,s of P1 (5), (7) is :class:`student_station.force_control.ForcePID`."""
    return g.k_n_m * (x_ref - x) + g.d_n_s_m * (xd_ref - xd)


def hold_force(x_hold: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains) -> np.ndarray:
    """Safe state: compliant hold of a pose, no force feed-forward."""
    return g.k_n_m * (x_hold - x) - g.d_n_s_m * xd


def blend(eta: float, u_ufic: np.ndarray, u_t: np.ndarray) -> np.ndarray:
    """u_s = η u_ufic,s + (1 − η) u_t,s, P1 (4)."""
    return eta * u_ufic + (1.0 - eta) * u_t
