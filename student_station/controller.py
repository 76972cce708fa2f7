"""Student robot control laws in task space (P1 (4)-(8)), as one compiled kernel per tick.

:func:`command` returns the translational task force (N, base frame) for :mod:`common.robot`,
from the teleoperation controller u_t,s (P1 (8)), the impedance part u_m,s of the unified
force/impedance controller (P1 (6)) and its force part u_f,s (P1 (5), (7): computed by
:class:`student_station.force_control.ForcePID` and passed through the energy tank).
"""

from __future__ import annotations

import numpy as np

from common.jit import kernel
from common.task_control import Gains


def gains_vector(teleop: Gains, impedance: Gains, hold: Gains) -> np.ndarray:
    """The gains :func:`command` reads: K_t, D_t, K_s, D_s, K_hold, D_hold."""
    return np.array(
        [teleop.k_n_m, teleop.d_n_s_m, impedance.k_n_m, impedance.d_n_s_m, hold.k_n_m, hold.d_n_s_m]
    )


@kernel(
    "void(f8, f8, in1, in1, in1, in1, in1, in1, in1, in1, in1, in1, in1, in1, f8[::1], f8[::1])"
)
def command(
    eta, w, x_d, xd_d, f_d, damping, x_ref, xd_ref, x, xd, u_f, ff, shaping, x_hold, gains, u
):  # fmt: skip
    """u_s = η u_m + (1 − η) u_t + u_f + η M_c ẍ_ref + (1 − η) u_shape (P1 (4)-(5)) into ``u``:

    - u_t = K_t (x_d − x) + D_t (ẋ_d − ẋ) + f_d, P1 (8): the teacher's position, velocity and
      the operator's force f_d (no inertial feed-forward: f_d, the operator's force on an
      identical, identically shaped robot, already carries it), plus the student's TDPA
      damping ``damping`` scaled so that (1 − η) u_t carries it whole;
    - u_m = K_s (x_ref − x) + D_s (ẋ_ref − ẋ), P1 (6) without its feed-forward, which is ``ff``
      (M_c ẍ_ref + C_c ẋ_ref, :func:`common.task_control.inertial_wrench`);
    - ``u_f``: the force part, already η-weighted and through the tank;
    - ``shaping``: the inertia shaping of teleoperation (:class:`InertiaShaper`).

    While the coupling ramps in (``w`` < 1) the command is blended from the safe hold
    K_hold (x_hold − x) − D_hold ẋ."""
    k_t, d_t, k_s, d_s, k_h, d_h = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5]
    carry = 1.0 / max(1.0 - eta, 1e-3)
    for i in range(3):
        u_t = k_t * (x_d[i] - x[i]) + d_t * (xd_d[i] - xd[i]) + f_d[i] + damping[i] * carry
        u_m = k_s * (x_ref[i] - x[i]) + d_s * (xd_ref[i] - xd[i])
        v = eta * u_m + (1.0 - eta) * u_t + u_f[i] + eta * ff[i] + (1.0 - eta) * shaping[i]
        if w < 1.0:
            v += (1.0 - w) * (k_h * (x_hold[i] - x[i]) - d_h * xd[i] - v)
        u[i] = v


@kernel("b1(in1, in1, in1, in1, f8)")
def finite(x_ref, xd_ref, xdd_ref, f_ref, omega):
    """Whether a reference is finite throughout (a bad one must never reach the controller)."""
    for i in range(3):
        if not (
            np.isfinite(x_ref[i])
            and np.isfinite(xd_ref[i])
            and np.isfinite(xdd_ref[i])
            and np.isfinite(f_ref[i])
        ):
            return False
    return np.isfinite(omega)
