"""The teacher robot as P2's haptic device: the force it renders on its handle, P2 (5), and the
device output u its handle gives in shared control (P2 §IV: "the pose of Touch is used to
correct the robot state").

Sign convention: f_e is the force the student's tool applies TO the dough (pressing down is −z;
rolling +y against the dough's resistance gives f_e,y > 0), so −f_e, the dough's reaction, is
what the hand feels: a press pushes the handle up, a resistance pushes it back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.jit import kernel


@dataclass(frozen=True)
class HapticConfig:
    """P2 (5)'s gains (P2 gives no values) and a bound on the rendered force."""

    # P2 (5)'s K_m, dimensionless. 1 renders the contact force as it is ("direct mapping",
    # P2 §IV.A): a hand pressing the handle down with f_z balances a student pressing with f_z.
    k_m: float = 1.0
    # N s/m, P2 (5)'s D_m (scaled by K_m, as printed). With the hand of the scenario (600 N/m,
    # 40 N s/m) on the TR's ≈ 2 kg apparent mass, 10 N s/m takes the handle's damping ratio
    # from 0.58 to 0.72; the lag it adds to a 9 cm/s stroke is 1.6 mm.
    d_m_n_s_m: float = 10.0
    # N: the rendered force's norm is scaled down to this (its direction kept). A stuck pin
    # (P2 Fig. 8: 6-8 N along y) under a 5 N press renders unclipped; a blow on the student's
    # side never throws the hand.
    f_max_n: float = 20.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k_m) and 0.0 <= self.k_m <= 10.0):
            raise ValueError(f"k_m must be in [0, 10], got {self.k_m}")
        if not (math.isfinite(self.d_m_n_s_m) and 0.0 <= self.d_m_n_s_m <= 1000.0):
            raise ValueError(f"d_m_n_s_m must be in [0, 1000] N s/m, got {self.d_m_n_s_m}")
        if not (math.isfinite(self.f_max_n) and 0.0 < self.f_max_n <= 200.0):
            raise ValueError(f"f_max_n must be in (0, 200] N, got {self.f_max_n}")


def render_feedback(
    f_e: np.ndarray, xd_m: np.ndarray, cfg: HapticConfig, out: np.ndarray | None = None
) -> np.ndarray:
    """f_m = K_m (−f_e − D_m ẋ_m) (3,), N, P2 (5), its norm bounded by ``f_max_n``, from the
    student's contact force ``f_e`` (3,), N, and the handle's velocity ``xd_m`` (3,), m/s;
    into ``out`` if given (C-contiguous float64), else a new array."""
    out = np.empty(3) if out is None else out
    render(f_e, xd_m, cfg.k_m, cfg.d_m_n_s_m, cfg.f_max_n, out)
    return out


@kernel("f8(in1, in1, f8, f8, f8, f8[::1])")
def render(f_e, xd_m, k_m, d_m, f_max, out):
    """P2 (5) into ``out``, scaled down to the norm ``f_max``; returns the norm before that."""
    s = 0.0
    for i in range(3):
        v = k_m * (-f_e[i] - d_m * xd_m[i])
        out[i] = v
        s += v * v
    norm = math.sqrt(s)
    if norm > f_max:
        scale = f_max / norm
        for i in range(3):
            out[i] *= scale
    return norm


@dataclass(frozen=True)
class DeviceOutput:
    """u = gain · (x_m − grasp) on the selected axes, 0 on the others (N): the handle's
    displacement from where the hand grasped it, P2's "pose of the Touch" that drives the
    student's correction dynamics P2 (22). Lifting the handle (+z) gives u_z > 0, which the
    student adds to its (negative) pressing force: less pressing."""

    grasp_m: tuple[float, float, float]  # m, base frame, the handle where the hand took it
    gain_n_m: float  # N/m
    axes: tuple[bool, bool, bool] = (False, False, True)  # the corrected DoF: the normal force

    def __post_init__(self) -> None:
        g = self.grasp_m
        if len(g) != 3 or not all(isinstance(v, float) and math.isfinite(v) for v in g):
            raise ValueError(f"grasp_m must be three finite floats (m), got {g!r}")
        if not (math.isfinite(self.gain_n_m) and 0.0 < self.gain_n_m <= 1e5):
            raise ValueError(f"gain_n_m must be in (0, 1e5] N/m, got {self.gain_n_m}")
        if len(self.axes) != 3 or not all(isinstance(a, bool) for a in self.axes):
            raise ValueError(f"axes must be three booleans (x, y, z), got {self.axes!r}")

    def u(self, x_m: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The device output (3,), N, for the handle at ``x_m`` (3,), m; into ``out`` if given."""
        out = np.empty(3) if out is None else out
        for i in range(3):
            out[i] = self.gain_n_m * (x_m[i] - self.grasp_m[i]) if self.axes[i] else 0.0
        return out
