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

    def __post_init__(self) -> None:
        for name in ("k_rot_nm_rad", "d_rot_nm_s_rad", "k_null_nm_rad", "d_null_nm_s_rad"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 < self.dq_brake_fraction < 1.0:
            raise ValueError(f"dq_brake_fraction must be in (0, 1), got {self.dq_brake_fraction}")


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


class Torque(NamedTuple):
    """``tau`` (7,) joint torque to apply; ``saturated`` whether any limit clipped it."""

    tau: np.ndarray
    saturated: bool


def rotation_error(R: np.ndarray, R_des: np.ndarray) -> np.ndarray:
    """Axis-angle vector (world frame) rotating ``R`` onto ``R_des``."""
    E = R_des @ R.T
    v = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = math.sqrt(v @ v)
    if s < 1e-12:
        return v
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    return v * (math.atan2(s, c) / s)


def inertial_wrench(dyn, xdd: np.ndarray) -> np.ndarray:
    """Feed-forward wrench (6,) of a tool acceleration ``xdd`` (3,) with the orientation held:
    Λ₆ ([ẍ; 0] − J̇q̇), i.e. M_c ẍ + C_c ẋ of P1 (6) for this task (the joint-space Coriolis
    and gravity terms are compensated in :func:`task_torque`). The translational inertia with the
    orientation held stiff is the block of Λ₆, not (J_v M⁻¹ J_vᵀ)⁻¹: 11.7 kg against 3.5 kg along
    x at the table, with a −3.5 kg x-z coupling."""
    a = np.empty(6)
    a[:3] = xdd
    a[3:] = 0.0
    return dyn.Lambda6 @ (a - dyn.dJdq)


@dataclass(frozen=True)
class ShapingConfig:
    """Inertia shaping of a teleoperated robot to a light, decoupled apparent mass.

    With the tool kept pointing down the Panda's translational inertia (the block of Λ₆) is
    11.7 kg along x at the table with a −3.5 kg x-z coupling: a handle drawn in a circle bobs in
    z, and the student's position channel (P1 (8)) pressed that into the sponge as ±1.6 N the
    operator never applied. Both robots are shaped alike, so the operator's force f_h, fed to the
    student in (8), still accelerates an identical robot (P1 §6.2.1: "two identical arms")."""

    mass_kg: float | None = 8.0  # apparent mass m_d; None: the robot's own (4 kg went unstable)
    cutoff_hz: float = 20.0  # low-pass of the measured acceleration

    def __post_init__(self) -> None:
        if self.mass_kg is not None and not 0.5 <= self.mass_kg <= 50.0:
            raise ValueError(f"shaping.mass_kg must be in [0.5, 50] kg, got {self.mass_kg}")
        if not 0.5 <= self.cutoff_hz <= 500.0:
            raise ValueError(f"shaping.cutoff_hz must be in [0.5, 500] Hz, got {self.cutoff_hz}")


class InertiaShaper:
    """u = (Λ₆[:3, :3] − m_d I) ẍ, ẍ differenced from the measured tool velocity and low-passed:
    the robot then answers a force as a mass m_d would (:class:`ShapingConfig`)."""

    def __init__(self, cfg: ShapingConfig, dt: float, xd0: np.ndarray) -> None:
        self.cfg = cfg
        self.dt = dt
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * cfg.cutoff_hz * dt)
        self._xd_prev = np.array(xd0, dtype=float)
        self.xdd = np.zeros(3)

    def step(self, dyn, xd: np.ndarray, elapsed: float | None = None) -> np.ndarray:
        """The shaping force for this tick (zeros when off); call once per tick, with the time
        ``elapsed`` since the last call if it was not one period (ticks coasted through)."""
        h = self.dt if elapsed is None else elapsed
        self.xdd += self._alpha * ((xd - self._xd_prev) / h - self.xdd)
        self._xd_prev[:] = xd
        if self.cfg.mass_kg is None:
            return np.zeros(3)
        return (dyn.Lambda6[:3, :3] - self.cfg.mass_kg * np.eye(3)) @ self.xdd


def task_torque(
    dyn,
    f_task: np.ndarray,
    q_nominal: np.ndarray,
    cfg: PostureConfig,
    moment: np.ndarray | None = None,
) -> Torque:
    """Joint torque realising the task force ``f_task`` (3,) at the tool for dynamics ``dyn``,
    with the orientation held by the rotational impedance (plus a feed-forward ``moment``).

    ``dyn`` is a refreshed :class:`common.dynamics.PandaDynamics` (any object with ``J``,
    ``Jbar_T``, ``R``, ``nle``, ``q``, ``dq``).
    """
    J, dq = dyn.J, dyn.dq
    wrench = np.empty(6)
    wrench[:3] = f_task
    wrench[3:] = cfg.k_rot_nm_rad * rotation_error(dyn.R, R_TOOL_DOWN) - cfg.d_rot_nm_s_rad * (
        J[3:] @ dq
    )
    if moment is not None:
        wrench[3:] += moment
    tau_null = cfg.k_null_nm_rad * (q_nominal - dyn.q) - cfg.d_null_nm_s_rad * dq
    # Dynamically consistent null space of the 6-D tool task: Nᵀ = I − Jᵀ (Λ J M⁻¹).
    tau = J.T @ (wrench - dyn.Jbar_T @ tau_null) + tau_null + dyn.nle
    return limit_torque(tau, dq, cfg)


def limit_torque(tau: np.ndarray, dq: np.ndarray, cfg: PostureConfig) -> Torque:
    """Brake joints near their velocity limit, then clamp to the torque limits."""
    over = np.abs(dq) - cfg.dq_brake_fraction * DQ_MAX_RAD_S
    braking = bool(over.max() > 0.0)
    if braking:
        tau = tau - cfg.d_brake_nm_s_rad * np.sign(dq) * np.maximum(over, 0.0)
    clipped = np.minimum(np.maximum(tau, -TAU_MAX_NM), TAU_MAX_NM)
    return Torque(clipped, braking or not np.array_equal(clipped, tau))
