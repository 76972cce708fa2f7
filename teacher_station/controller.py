"""Teacher robot control in task space (P1 (1)-(2)), as one compiled kernel per tick."""

from __future__ import annotations

import numpy as np

from common.jit import kernel
from common.task_control import Gains


def render_force(f_ext_s: np.ndarray, render_gain: float = 1.0) -> np.ndarray:
    """The SR's contact reaction on the handle: −f_ext,s (the table pushes back on the hand)."""
    return -render_gain * np.asarray(f_ext_s, dtype=float)


def gains_vector(pd_plus: Gains, hold: Gains, hold_normal: Gains) -> np.ndarray:
    """The gains :func:`command` reads: K_t, D_t of the pull, K_hold, D_hold across the table
    (x, y), then along its normal (z)."""
    return np.array(
        [pd_plus.k_n_m, pd_plus.d_n_s_m, hold.k_n_m, hold.d_n_s_m, hold_normal.k_n_m,
         hold_normal.d_n_s_m]
    )  # fmt: skip


@kernel("void(f8, f8, in1, in1, in1, f8, f8, in1, in1, in1, f8[::1], f8[::1], f8[::1])")
def command(eta_s, w, x_s, xd_s, f_render, d_z, floor_m, x, xd, x_hold, gains, u_remote, u):
    """The handle's task force into ``u`` (and its remote part into ``u_remote``):

    u_remote = w (η u_t + (1 − η) u_floor + D_z) + f_render: the η-gated PD+ pull u_t =
    K_t (x_s − x) + D_t (ẋ_s − ẋ) of the TR towards the SR (P1 (1)-(2)); a floor along the table's
    normal ``floor_m`` below the SR's tool, u_floor = K_t (z_s − floor_m − z) − D_t (ż − ż_s)
    while the handle is below it (none above): the handle never sinks further below the tool
    than the contact's own compliance puts it, whatever the contact rendered (a student that
    holds or ramps its coupling in after a stall renders less than the hand presses); a damper
    −d_z ż along the normal against a delayed contact (0 on a fast link), and the SR's rendered
    contact ``f_render``; while the coupling ramps in (``w`` < 1) the safe hold K_hold (x_hold −
    x) − D_hold ẋ (per axis) is added with weight 1 − w."""
    k_t, d_t = gains[0], gains[1]
    for i in range(3):
        k_h, d_h = (gains[4], gains[5]) if i == 2 else (gains[2], gains[3])
        pull = eta_s * (k_t * (x_s[i] - x[i]) + d_t * (xd_s[i] - xd[i]))
        if i == 2:
            pull -= d_z * xd[2]
            depth = x_s[2] - floor_m - x[2]
            if depth > 0.0:
                pull += (1.0 - eta_s) * (k_t * depth + d_t * (xd_s[2] - xd[2]))
        r = w * pull + f_render[i]
        u_remote[i] = r
        v = r
        if w < 1.0:
            v += (1.0 - w) * (k_h * (x_hold[i] - x[i]) - d_h * xd[i])
        u[i] = v
