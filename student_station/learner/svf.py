"""State-variable filter: a second-order low-pass whose states are x_f, ẋ_f and ẍ_f.

Raw double differentiation of a noisy position amplifies noise about a thousandfold; this
filter gives smooth derivatives at the price of a group delay of about 2ζ/ω_c at low
frequency, which the learner compensates.
"""

from __future__ import annotations

import numpy as np

from common.jit import kernel
from student_station.learner.config import FilterConfig


class StateVariableFilter:
    def __init__(self, cfg: FilterConfig, n: int) -> None:
        self.wc2 = cfg.omega_c_rad_s**2
        self.two_zeta_wc = 2.0 * cfg.zeta * cfg.omega_c_rad_s
        self.x = np.zeros(n)
        self.v = np.zeros(n)
        self.a = np.zeros(n)
        self.started = False

    def step(self, u: np.ndarray, dt: float) -> None:
        """ẍ_f = ω_c² (u − x_f) − 2ζω_c ẋ_f, semi-implicit Euler."""
        if not self.started:
            self.x[:] = u
            self.started = True
        svf_step(u, dt, self.wc2, self.two_zeta_wc, self.x, self.v, self.a)


@kernel("void(f8[::1], f8, f8, f8, f8[::1], f8[::1], f8[::1])")
def svf_step(u, dt, wc2, two_zeta_wc, x, v, a):
    for i in range(u.shape[0]):
        a[i] = wc2 * (u[i] - x[i]) - two_zeta_wc * v[i]
        v[i] += dt * a[i]
        x[i] += dt * v[i]
