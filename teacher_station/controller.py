"""Teacher robot control in task space (P1 (1)-(2)), pure numpy."""

from __future__ import annotations

import numpy as np

from common.task_control import Gains


def pull_force(
    eta: float, x_s: np.ndarray, xd_s: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains
) -> np.ndarray:
    """η u_t: the η-gated PD+ pull of the TR towards the SR, P1 (1)-(2). The TR's full command
    adds the rendered contact, :func:`render_force`."""
    return eta * (g.k_n_m * (x_s - x) + g.d_n_s_m * (xd_s - xd))


def render_force(f_ext_s: np.ndarray, render_gain: float = 1.0) -> np.ndarray:
    """The SR's contact reaction on the handle: −f_ext,s (the table pushes back on the hand)."""
    return -render_gain * f_ext_s


def hold_force(x_hold: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains) -> np.ndarray:
    """Safe state of the handle: a soft hold of a pose, no remote force."""
    return g.k_n_m * (x_hold - x) - g.d_n_s_m * xd
