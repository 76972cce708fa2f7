"""Hybrid force/position control in the translational task space, P2 (14)-(19).

f_task = M_p [K (x_d − x) + D (ẋ_d − ẋ)] + M_f [u_fc − D_f ẋ], with M_p = diag(s), M_f = I − M_p
(P2 (18)-(19)): the position-controlled axes (s_i = 1) are an impedance, P2 (14) without its
feed-forward k_t (the caller adds ``common.task_control.inertial_wrench``); the force-controlled
axes get the PI force command u_fc of P2 (15)-(16) and a damping D_f of their velocity. The arm
turns f_task into joint torques itself (Jᵀ f_task in ``common.task_control.task_torque``), and
rotations stay under its stiff rotational impedance (always position-controlled).

Sign convention (that of ``student_station.force_control``): f_d and f_meas are forces the tool
applies TO the environment (pressing down is −z), and f_task pushes the tool. P2's ℑ_ee is the
wrench the environment applies to the end effector, the opposite sign, so P2's Δf = ℑ_ee − ℑ_d
is f_d − f_meas here, and u_fc = f_d + K_fp (f_d − f_meas) + K_fi ∫(f_d − f_meas) dt. The
feed-forward f_d is an addition to P2 (16), which has none (``feedforward=False`` gives P2's
form): with it, the integral only carries the model error, not the whole force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.jit import kernel
from student_station.force_control import ForceControlConfig, ForcePID


@dataclass(frozen=True)
class SelectionConfig:
    """The selection s_i of P2 (19) per translational axis (x, y, z): True is position-
    controlled, False force-controlled. Rolling: x-y position, z force."""

    position: tuple[bool, bool, bool] = (True, True, False)

    def __post_init__(self) -> None:
        if len(self.position) != 3 or not all(isinstance(s, bool) for s in self.position):
            raise ValueError(f"position must be three booleans (x, y, z), got {self.position!r}")

    @property
    def m_p(self) -> np.ndarray:
        """M_p = diag(s) (3, 3), P2 (19)."""
        return np.diag(np.array(self.position, dtype=float))

    @property
    def m_f(self) -> np.ndarray:
        """M_f = I − M_p (3, 3), P2 (18)."""
        return np.eye(3) - self.m_p


def _triple(name: str, value: tuple[float, float, float], lo: float, hi: float, unit: str) -> None:
    """Raise ValueError unless ``value`` is three finite numbers in [lo, hi]."""
    if len(value) != 3 or not all(
        isinstance(v, int | float) and math.isfinite(v) and lo <= v <= hi for v in value
    ):
        raise ValueError(f"{name} must be three numbers in [{lo:g}, {hi:g}] {unit}, got {value!r}")


@dataclass(frozen=True)
class HybridConfig:
    """Gains of the hybrid controller.

    Stability of a force axis (mass m on a contact of stiffness k_e, f = k_e δ): the net force
    on the mass is u_fc − D_f ż − f = (1 + K_fp)(f_d − f) + K_fi ∫(f_d − f) dt − D_f ż (with or
    without the feed-forward, which only moves the forcing), so m/k_e f⃛ + D_f/k_e f̈ +
    (1 + K_fp) ḟ + K_fi f = K_fi f_d, and Routh gives
    K_fi < D_f (1 + K_fp)/m whatever k_e (no position spring acts on a force axis). The 1 kHz
    loop on the raw force meets this bound to 2-5%. Through ``ForceKalman`` (q = 1e3: about a
    second-order low-pass of 49 rad/s) the filter's lag at the contact mode √(k_e/m) bounds
    K_fp by D_f on an undamped contact, but the contacts the pin meets are damped: the dough is
    viscoelastic (c = k τ_r, τ_r = 10 ms) and the table's contact is MuJoCo's 100 kN/m with
    600 N s/m. On those the defaults stay stable with K_fp × 1.5 or K_fi × 1.5 for m = 5-8 kg
    (the linearised loop, ``tests/test_hybrid.py``; a 5 N press on the table holds ±0.05 N).
    D_f is kept low because it resists the tool's sinking into a yielding dough (D_f ż): at
    400 N s/m the force lags by 1-2 N while the pin sinks into its rolling depth, and the
    overshoot after it doubles the rolling resistance of the first stroke.
    """

    selection: SelectionConfig = field(default_factory=SelectionConfig)
    # K, D of P2 (14) on the position axes: the student's impedance (StudentConfig.impedance)
    k_n_m: tuple[float, float, float] = (2000.0, 2000.0, 2000.0)
    d_n_s_m: tuple[float, float, float] = (100.0, 100.0, 100.0)
    # D_f: damping of a force axis's velocity; it alone damps the contact mode (see above)
    d_f_n_s_m: float = 150.0
    k_fp: float = 0.5  # K_fp of P2 (16) (N/N)
    k_fi: float = 20.0  # K_fi of P2 (16) (1/s)
    # clamp of K_fi ∫Δf dt (anti-windup): with f_d fed forward the integral only carries model
    # errors (a few N); a larger one, wound up while the reference moves, lifts the tool off
    integral_limit_n: float = 5.0
    feedforward: bool = True  # add f_d to u_fc (not in P2 (16); False gives P2's form)

    def __post_init__(self) -> None:
        _triple("k_n_m", self.k_n_m, 0.0, 20_000.0, "N/m")
        _triple("d_n_s_m", self.d_n_s_m, 0.0, 2_000.0, "N s/m")
        if not (math.isfinite(self.d_f_n_s_m) and 0.0 <= self.d_f_n_s_m <= 2_000.0):
            raise ValueError(f"d_f_n_s_m must be in [0, 2000] N s/m, got {self.d_f_n_s_m}")
        if not (math.isfinite(self.k_fp) and 0.0 <= self.k_fp <= 100.0):
            raise ValueError(f"k_fp must be in [0, 100] N/N, got {self.k_fp}")
        if not (math.isfinite(self.k_fi) and 0.0 <= self.k_fi <= 1000.0):
            raise ValueError(f"k_fi must be in [0, 1000] 1/s, got {self.k_fi}")
        if not (math.isfinite(self.integral_limit_n) and 0.0 <= self.integral_limit_n <= 200.0):
            raise ValueError(f"integral_limit_n must be in [0, 200] N, got {self.integral_limit_n}")
        if not isinstance(self.feedforward, bool):
            raise ValueError(f"feedforward must be a bool, got {self.feedforward!r}")

    def force_pid(self) -> ForceControlConfig:
        """The PI of P2 (16) as a ``ForcePID`` config (k_d = 0), on all three axes: the
        controller feeds it zero error on the position axes."""
        return ForceControlConfig(
            k_p=self.k_fp,
            k_i=self.k_fi,
            k_d=0.0,
            axes=(True, True, True),
            integral_limit_n=self.integral_limit_n,
        )


class HybridForcePosition:
    """f_task = M_p u_ic + M_f (u_fc − D_f ẋ), P2 (14)-(19), translational (N)."""

    def __init__(self, cfg: HybridConfig) -> None:
        self.cfg = cfg
        self.pid = ForcePID(cfg.force_pid())
        self.selection = cfg.selection
        self.s = np.array(cfg.selection.position, dtype=float)  # diagonal of M_p
        # [K (3), D (3), D_f, feed-forward (0/1)]
        self._gains = np.array([*cfg.k_n_m, *cfg.d_n_s_m, cfg.d_f_n_s_m, float(cfg.feedforward)])
        self._f_d = np.zeros(3)  # f_d on the force axes (0 on the position axes)
        self._f_meas = np.zeros(3)
        self.u_fc = np.zeros(3)  # the last PI command u_fc (N), 0 on the position axes

    def reset(self) -> None:
        """Forget the PI's integral (e.g. on contact loss or a change of phase)."""
        self.pid.reset()
        self.u_fc[:] = 0.0

    def set_selection(self, selection: SelectionConfig) -> None:
        """Change M_p at run time; the PI restarts on the axes that switch."""
        s = np.array(selection.position, dtype=float)
        switched = s != self.s
        self.pid.integral[switched] = 0.0
        self.pid.derivative[switched] = 0.0
        self.selection = selection
        self.s[:] = s

    def step(
        self,
        x: np.ndarray,
        xd: np.ndarray,
        x_d: np.ndarray,
        xd_d: np.ndarray,
        f_d: np.ndarray,
        f_meas: np.ndarray,
        dt: float,
        integrate: float = 1.0,
    ) -> np.ndarray:
        """f_task (3,) N from the tool's position x (m) and velocity ẋ (m/s), the references
        x_d, ẋ_d, the desired force f_d and the measured (filtered) force f_meas (N, applied to
        the environment), P2 (14)-(19). ``integrate`` in [0, 1] scales this tick's integrator
        update (``ForcePID.step``)."""
        masked_inputs(f_d, f_meas, self.s, self._f_d, self._f_meas)
        u_fc = self.pid.step(self._f_d, self._f_meas, dt, integrate)
        out = np.empty(3)
        hybrid_force(x, xd, x_d, xd_d, self._f_d, u_fc, self.s, self._gains, self.u_fc, out)
        return out


@kernel("void(in1, in1, f8[::1], f8[::1], f8[::1])")
def masked_inputs(f_d, f_meas, s, f_d_out, f_meas_out):
    """f_d and f_meas on the force axes (M_f f), zero on the position axes (selected, not
    multiplied: a position axis's measurement reaches nothing, not even as a NaN)."""
    for i in range(3):
        force_axis = s[i] == 0.0
        f_d_out[i] = f_d[i] if force_axis else 0.0
        f_meas_out[i] = f_meas[i] if force_axis else 0.0


@kernel("void(in1, in1, in1, in1, f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])")
def hybrid_force(x, xd, x_d, xd_d, f_d_f, u_pid, s, gains, u_fc, out):
    """out = M_p [K (x_d − x) + D (ẋ_d − ẋ)] + M_f [u_fc − D_f ẋ], P2 (14)-(19); u_fc is the
    PID's command less f_d without feed-forward (P2 (16)); s_i ∈ {0, 1} selects the term."""
    d_f, feedforward = gains[6], gains[7]
    for i in range(3):
        u_fc[i] = u_pid[i] - (1.0 - feedforward) * f_d_f[i]
        if s[i] == 1.0:
            out[i] = gains[i] * (x_d[i] - x[i]) + gains[3 + i] * (xd_d[i] - xd[i])  # P2 (14)
        else:
            out[i] = u_fc[i] - d_f * xd[i]  # P2 (16), damped
