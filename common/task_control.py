"""Task-space control building blocks shared by both stations (P1 §3.1), pure numpy.

A station's controller decides the translational task force ``f_task`` (P1 (2), (6)-(8)); this
module turns it into joint torques: ``τ = Jₚᵀ f_task + J_rᵀ m_rot + nle + Nᵀ τ_null``, i.e.
gravity and Coriolis compensation, a high-stiffness orientation impedance, and a compliant
null-space posture task projected with the dynamically consistent projector, then clamps to the
real Panda's torque limits and brakes joints approaching their velocity limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from common.jit import kernel
from common.linalg import cholesky, sym_eig3
from common.panda import DQ_MAX_RAD_S, TAU_MAX_NM

# Tool pointing straight down (tool z along world -z), the pose of both robots' tools.
R_TOOL_DOWN = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class PostureConfig:
    """Orientation impedance, null-space posture and limit handling."""

    k_rot_nm_rad: float = 150.0  # high-stiffness rotational impedance
    d_rot_nm_s_rad: float = 12.0
    k_null_nm_rad: float = 10.0  # compliant, best-effort posture in the null space
    d_null_nm_s_rad: float = 2.0
    dq_brake_fraction: float = 0.9  # start braking a joint at this fraction of its speed limit
    d_brake_nm_s_rad: float = 20.0
    # a stalled arm's brakes hold each joint where they engaged, as a Panda's do: a critically
    # damped hold of this natural frequency on each joint's own inertia (its stiffness
    # M_jj ω², 1-2·10⁴ N m/rad on the shoulder joints) stops an arm moving at 0.26 m/s within
    # 1.3 mm, and gives a pressed tool's reaction (about 10 N m there at 20 N) under 1 mm: the
    # tool neither rises off its contact nor sinks into it; 150 rad/s already rings (the
    # joints' coupling, which the diagonal M_jj leaves out)
    brake_omega_rad_s: float = 100.0

    def __post_init__(self) -> None:
        if not 0.0 < self.brake_omega_rad_s <= 300.0:
            raise ValueError(
                f"brake_omega_rad_s must be in (0, 300] rad/s, got {self.brake_omega_rad_s}"
            )
        for name in ("k_rot_nm_rad", "d_rot_nm_s_rad", "k_null_nm_rad", "d_null_nm_s_rad"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 < self.dq_brake_fraction < 1.0:
            raise ValueError(f"dq_brake_fraction must be in (0, 1), got {self.dq_brake_fraction}")
        gains = (self.k_rot_nm_rad, self.d_rot_nm_s_rad, self.k_null_nm_rad, self.d_null_nm_s_rad)
        gains += (self.dq_brake_fraction, self.d_brake_nm_s_rad)
        object.__setattr__(self, "gains", np.array(gains, dtype=float))


@dataclass(frozen=True)
class Gains:
    """A translational stiffness and damping (isotropic)."""

    k_n_m: float
    d_n_s_m: float

    def __post_init__(self) -> None:
        if not 0.0 <= self.k_n_m <= 20_000.0:
            raise ValueError(f"k_n_m must be in [0, 20000] N/m, got {self.k_n_m}")
        if not 0.0 <= self.d_n_s_m <= 2_000.0:
            raise ValueError(f"d_n_s_m must be in [0, 2000] N s/m, got {self.d_n_s_m}")


def hold_force(x_hold: np.ndarray, x: np.ndarray, xd: np.ndarray, g: Gains) -> np.ndarray:
    """A station's safe state: a compliant hold of the pose ``x_hold``, no force feed-forward."""
    return g.k_n_m * (x_hold - x) - g.d_n_s_m * xd


class Torque(NamedTuple):
    """``tau`` (7,) joint torque to apply; ``saturated`` whether any limit changed it (a joint
    braked near its speed limit, or a torque clamped); ``clamped`` whether a torque was."""

    tau: np.ndarray
    saturated: bool
    clamped: bool


def inertial_wrench(dyn, xdd: np.ndarray) -> np.ndarray:
    """Feed-forward wrench (6,) of a tool acceleration ``xdd`` (3,) with the orientation held:
    Λ₆ ([ẍ; 0] − J̇q̇), i.e. M_c ẍ + C_c ẋ of P1 (6) for this task (the joint-space Coriolis
    and gravity terms are compensated in :func:`task_torque`). The translational inertia with the
    orientation held stiff is the block of Λ₆, not (J_v M⁻¹ J_vᵀ)⁻¹: 11.7 kg against 3.5 kg along
    x at the table, with a −3.5 kg x-z coupling."""
    out = np.empty(6)
    _inertial_wrench(dyn.Lambda6, dyn.dJdq, np.asarray(xdd, dtype=float), out)
    return out


@kernel("void(f8[:, ::1], f8[::1], f8[:], f8[::1])")
def _inertial_wrench(Lambda6, dJdq, xdd, out):
    for i in range(6):
        s = 0.0
        for k in range(6):
            a = (xdd[k] if k < 3 else 0.0) - dJdq[k]
            s += Lambda6[i, k] * a
        out[i] = s


@dataclass(frozen=True)
class ShapingConfig:
    """Inertia shaping of a teleoperated robot to a light, decoupled apparent mass.

    With the tool kept pointing down the Panda's translational inertia (the block of Λ₆) is
    11.7 kg along x at the table with a −3.5 kg x-z coupling: a handle drawn in a circle bobs in
    z, and the student's position channel (P1 (8)) pressed that into the sponge as ±1.6 N the
    operator never applied. Both robots are shaped alike, so the operator's force f_h, fed to the
    student in (8), still accelerates an identical robot (P1 §6.2.1: "two identical arms")."""

    mass_kg: float | None = 8.0  # apparent mass m_d; None: the robot's own
    cutoff_hz: float = 20.0  # low-pass of the measured acceleration
    # the acceleration feedback is kept this factor inside its stability bounds, measured on
    # the arm's least inertia (see InertiaShaper)
    gain_margin: float = 2.0

    def __post_init__(self) -> None:
        if self.mass_kg is not None and not 0.5 <= self.mass_kg <= 50.0:
            raise ValueError(f"shaping.mass_kg must be in [0.5, 50] kg, got {self.mass_kg}")
        if not 0.5 <= self.cutoff_hz <= 500.0:
            raise ValueError(f"shaping.cutoff_hz must be in [0.5, 500] Hz, got {self.cutoff_hz}")
        if not 1.0 <= self.gain_margin <= 10.0:
            raise ValueError(f"shaping.gain_margin must be in [1, 10], got {self.gain_margin}")


class InertiaShaper:
    """u = A ẍ, ẍ differenced from the measured tool velocity and low-passed, A = Λ₆[:3, :3] −
    m_d I: the robot then answers a force as a mass m_d would (:class:`ShapingConfig`).

    This is acceleration feedback, positive where the arm is heavier than m_d, and it is stable
    only while its gain r = A / Λ_true stays inside 1 − 2/α < r < 1 (α the filter's per-tick
    gain; the first-order filter and one-tick differencing, derived in docs/decisions.md).
    Λ₆'s block is the arm's inertia only while the orientation impedance holds the wrist; at
    the filter's 20 Hz it does not, and the arm is as light as Λ_v = (J_v M⁻¹ J_vᵀ)⁻¹, the
    least inertia it has in any direction (3.5 kg along x at the table against Λ₆'s 11.7 kg).
    So A is taken in the metric of Λ_v (A = L B Lᵀ, Λ_v = L Lᵀ) and B's eigenvalues are
    clamped ``gain_margin`` inside those bounds: where the arm cannot be shaped to m_d stably
    it is shaped as far as it can be. Unclamped, a free arm pushed at 0.15 m/s gains energy
    and flies off within 2 s."""

    def __init__(self, cfg: ShapingConfig, dt: float, xd0: np.ndarray) -> None:
        self.cfg = cfg
        self.dt = dt
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * cfg.cutoff_hz * dt)
        self._bounds = np.array([1.0 - 2.0 / self._alpha, 1.0]) / cfg.gain_margin
        self._xd_prev = np.array(xd0, dtype=float)
        self.xdd = np.zeros(3)
        self._scratch = np.zeros((3, 3, 3))

    def step(self, dyn, xd: np.ndarray, elapsed: float | None = None) -> np.ndarray:
        """The shaping force for this tick (zeros when off); call once per tick, with the time
        ``elapsed`` since the last call if it was not one period (ticks coasted through)."""
        h = self.dt if elapsed is None else elapsed
        out = np.zeros(3)
        m_d = -1.0 if self.cfg.mass_kg is None else self.cfg.mass_kg
        _shape(
            dyn.Lambda6, dyn.Lambda, xd, self._xd_prev, self.xdd, self._alpha, h, m_d,
            self._bounds, self._scratch, out,
        )  # fmt: skip
        return out


@kernel(
    "void(f8[:, ::1], f8[:, ::1], f8[:], f8[::1], f8[::1], f8, f8, f8, f8[::1], f8[:, :, ::1],"
    " f8[::1])"
)
def _shape(Lambda6, Lambda_v, xd, xd_prev, xdd, alpha, h, m_d, bounds, scratch, out):
    """ẍ low-passed from the differenced velocity; out = L V clamp(W) Vᵀ Lᵀ ẍ with
    L⁻¹ (Λ₆[:3, :3] − m_d I) L⁻ᵀ = V W Vᵀ, Λ_v = L Lᵀ (m_d < 0: the robot's own mass, off)."""
    for i in range(3):
        xdd[i] += alpha * ((xd[i] - xd_prev[i]) / h - xdd[i])
        xd_prev[i] = xd[i]
    if m_d < 0.0:
        return
    L, B, V = scratch[0], scratch[1], scratch[2]
    if not cholesky(Lambda_v, L):
        return  # a singular pose: no shaping (the stations' finiteness checks see the rest)
    for i in range(3):  # B = Λ₆[:3, :3] − m_d I, symmetrised
        for j in range(3):
            B[i, j] = 0.5 * (Lambda6[i, j] + Lambda6[j, i]) - (m_d if i == j else 0.0)
    for c in range(3):  # B ← L⁻¹ B, by columns
        for i in range(3):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * B[k, c]
            B[i, c] = s / L[i, i]
    for r in range(3):  # B ← B L⁻ᵀ, by rows
        for i in range(3):
            s = B[r, i]
            for k in range(i):
                s -= L[i, k] * B[r, k]
            B[r, i] = s / L[i, i]
    for i in range(3):
        for j in range(i):
            B[i, j] = B[j, i] = 0.5 * (B[i, j] + B[j, i])
    w = np.empty(3)
    sym_eig3(B, w, V)
    y = np.empty(3)
    for i in range(3):  # y = Lᵀ ẍ
        s = 0.0
        for k in range(i, 3):
            s += L[k, i] * xdd[k]
        y[i] = s
    z = np.empty(3)
    for i in range(3):  # z = clamp(W) Vᵀ y
        s = 0.0
        for k in range(3):
            s += V[k, i] * y[k]
        z[i] = min(max(w[i], bounds[0]), bounds[1]) * s
    for i in range(3):  # out = L V z
        s = 0.0
        for k in range(3):
            s += V[i, k] * z[k]
        y[i] = s
    for i in range(3):
        s = 0.0
        for k in range(i + 1):
            s += L[i, k] * y[k]
        out[i] = s


def task_torque(
    dyn,
    f_task: np.ndarray,
    q_nominal: np.ndarray,
    cfg: PostureConfig,
    moment: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> Torque:
    """Joint torque realising the task force ``f_task`` (3,) at the tool for dynamics ``dyn``,
    with the orientation held by the rotational impedance (plus a feed-forward ``moment``),
    written into ``out`` (7,) if given.

    ``dyn`` is a refreshed :class:`common.dynamics.PandaDynamics` (any object with ``J``,
    ``Jbar_T``, ``R``, ``nle``, ``q``, ``dq``).
    """
    tau = np.empty(7) if out is None else out
    code = _task_torque(
        dyn.J,
        dyn.Jbar_T,
        dyn.R,
        dyn.nle,
        dyn.q,
        dyn.dq,
        np.asarray(f_task, dtype=float),
        _ZERO3 if moment is None else np.asarray(moment, dtype=float),
        q_nominal,
        R_TOOL_DOWN,
        cfg.gains,
        tau,
    )
    return Torque(tau, code != 0, code & 2 != 0)


_ZERO3 = np.zeros(3)


_DQ_MAX = np.array(DQ_MAX_RAD_S, dtype=float)
_TAU_MAX = np.array(TAU_MAX_NM, dtype=float)


@kernel("i8(f8[::1], f8[::1], f8, f8)")
def _limit(tau, dq, brake_fraction, d_brake):
    """Brake joints past ``brake_fraction`` of their speed limit, then clamp to the torque
    limits, in place; bit 0: a joint braked, bit 1: a torque clamped."""
    changed = 0
    for j in range(7):
        over = abs(dq[j]) - brake_fraction * _DQ_MAX[j]
        if over > 0.0:
            tau[j] -= d_brake * over * (1.0 if dq[j] > 0.0 else -1.0 if dq[j] < 0.0 else 0.0)
            changed |= 1
        if tau[j] > _TAU_MAX[j]:
            tau[j] = _TAU_MAX[j]
            changed |= 2
        elif tau[j] < -_TAU_MAX[j]:
            tau[j] = -_TAU_MAX[j]
            changed |= 2
    return changed


@kernel(
    "i8(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[:], f8[:], f8[::1],"
    " f8[:, ::1], f8[::1], f8[::1])"
)
def _task_torque(J, Jbar_T, R, nle, q, dq, f_task, moment, q_nominal, R_des, gains, tau):
    """τ = Jᵀ (w − J̄ᵀ τ₀) + τ₀ + nle, w = [f_task; K_r e_R − D_r ω + m], τ₀ the posture
    torque (Nᵀ = I − Jᵀ J̄ᵀ: the dynamically consistent null space), then the limits.
    ``gains``: k_rot, d_rot, k_null, d_null, brake fraction, d_brake."""
    k_rot, d_rot, k_null, d_null = gains[0], gains[1], gains[2], gains[3]
    # orientation error: the axis-angle vector rotating R onto R_des, from E = R_des Rᵀ
    E = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            E[i, j] = R_des[i, 0] * R[j, 0] + R_des[i, 1] * R[j, 1] + R_des[i, 2] * R[j, 2]
    vx = 0.5 * (E[2, 1] - E[1, 2])
    vy = 0.5 * (E[0, 2] - E[2, 0])
    vz = 0.5 * (E[1, 0] - E[0, 1])
    sn = math.sqrt(vx * vx + vy * vy + vz * vz)
    if sn >= 1e-12:
        f = math.atan2(sn, 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)) / sn
        vx *= f
        vy *= f
        vz *= f
    w = np.empty(6)
    w[0], w[1], w[2] = f_task[0], f_task[1], f_task[2]
    rot = (vx, vy, vz)
    for i in range(3):
        om = 0.0
        for j in range(7):
            om += J[3 + i, j] * dq[j]
        w[3 + i] = k_rot * rot[i] - d_rot * om + moment[i]
    t0 = np.empty(7)
    for j in range(7):
        t0[j] = k_null * (q_nominal[j] - q[j]) - d_null * dq[j]
    for i in range(6):
        s = 0.0
        for j in range(7):
            s += Jbar_T[i, j] * t0[j]
        w[i] -= s
    for j in range(7):
        s = t0[j] + nle[j]
        for i in range(6):
            s += J[i, j] * w[i]
        tau[j] = s
    return _limit(tau, dq, gains[4], gains[5])


def limit_torque(tau: np.ndarray, dq: np.ndarray, cfg: PostureConfig) -> Torque:
    """Brake joints near their velocity limit, then clamp to the torque limits."""
    out = np.array(tau, dtype=float)
    code = _limit(out, np.asarray(dq, dtype=float), cfg.dq_brake_fraction, cfg.d_brake_nm_s_rad)
    return Torque(out, code != 0, code & 2 != 0)
