"""A small test plant for the rolling controllers: a point mass (the tool with the arm's
apparent mass), free in x-y, above a surface along z, at 1 kHz; a closed-loop runner for
``HybridForcePosition`` and the linearised force loop's spectral radius.

Sign convention of the project: ``force()`` is the force the tool applies TO the environment
(pressing down is −z); the environment pushes the tool with its opposite. The mass integrates
m ẍ = u − f_env by semi-implicit Euler (gravity is compensated by the arm's controller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from student_station.hybrid import HybridConfig, HybridForcePosition
from student_station.kalman import ForceKalman, ForceKalmanConfig, steady_state

DT = 0.001


@dataclass(frozen=True)
class Spring:
    """A stiff contact below z = ``top_m``: the tool pushes it with k δ + c δ̇ (never pulling),
    δ the penetration; damped like the dough (c = k τ_r, τ_r = 10 ms) unless told."""

    top_m: float = 0.0
    k_n_m: float = 20_000.0
    c_n_s_m: float = 200.0

    def push_n(self, depth_m: float, rate_m_s: float = 0.0) -> float:
        """|f_z| (N) the tool applies at a penetration ``depth_m`` > 0 growing at ``rate_m_s``."""
        return max(self.k_n_m * depth_m + self.c_n_s_m * rate_m_s, 0.0)


@dataclass(frozen=True)
class Plateau:
    """A plastic-like contact: stiff (k) at first, saturating at ``yield_n``, then a residual
    stiffness ``k_res`` (the contact patch growing as the tool sinks):
    |f| = yield (1 − exp(−k δ / yield)) + k_res δ."""

    top_m: float = 0.0
    k_n_m: float = 20_000.0
    yield_n: float = 4.0
    k_res_n_m: float = 500.0

    def push_n(self, depth_m: float, rate_m_s: float = 0.0) -> float:
        return self.yield_n * -math.expm1(-self.k_n_m * depth_m / self.yield_n) + (
            self.k_res_n_m * depth_m
        )


@dataclass(frozen=True)
class Stop:
    """A rigid wall across x at ``x_m``, which the tool meets moving towards +x."""

    x_m: float = 0.0
    k_n_m: float = 1e6


class PointMass:
    """The tool: mass ``mass_kg`` at ``x`` (3,) m with velocity ``xd`` (3,) m/s, touching
    ``surface`` along z (and a ``stop`` along x, if any), its force measured with Gaussian noise
    of std ``noise_n`` per axis."""

    def __init__(
        self,
        surface: Spring | Plateau,
        x0: np.ndarray,
        mass_kg: float = 5.0,
        noise_n: float = 0.4,
        seed: int = 0,
        stop: Stop | None = None,
    ) -> None:
        self.surface = surface
        self.stop = stop
        self.m = mass_kg
        self.noise_n = noise_n
        self.x = np.array(x0, dtype=float)
        self.xd = np.zeros(3)
        self.rng = np.random.default_rng(seed)

    def force(self) -> np.ndarray:
        """The true force (3,) N the tool applies to the environment."""
        f = np.zeros(3)
        depth = self.surface.top_m - self.x[2]
        if depth > 0.0:
            f[2] = -self.surface.push_n(depth, -self.xd[2])
        if self.stop is not None and self.x[0] > self.stop.x_m:
            f[0] = self.stop.k_n_m * (self.x[0] - self.stop.x_m)
        return f

    def measure(self) -> np.ndarray:
        """The force with the sensor's noise (3,) N."""
        return self.force() + self.noise_n * self.rng.standard_normal(3)

    def step(self, u: np.ndarray, dt: float = DT) -> None:
        """Advance by dt under the task force ``u`` (3,) N."""
        self.xd += (np.asarray(u) - self.force()) / self.m * dt
        self.x += self.xd * dt


class Run(NamedTuple):
    """A closed-loop run: the true force ``f`` (n, 3) N, the command ``u`` (n, 3) N and the
    tool's position ``x`` (n, 3) m, per tick."""

    f: np.ndarray
    u: np.ndarray
    x: np.ndarray


def run_hybrid(
    plant: PointMass,
    ctl: HybridForcePosition,
    kf: ForceKalman | None,
    x_d: np.ndarray,
    f_d: np.ndarray,
    seconds: float,
) -> Run:
    """Step ``plant`` under ``ctl`` for ``seconds`` at 1 kHz, the force measured through ``kf``
    (raw if None), the references held."""
    n = round(seconds / DT)
    out = Run(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))
    xd_d = np.zeros(3)
    for k in range(n):
        z = plant.measure()
        f = z if kf is None else kf.step(z, DT)
        u = ctl.step(plant.x, plant.xd, x_d, xd_d, f_d, f, DT)
        out.f[k], out.u[k], out.x[k] = plant.force(), u, plant.x
        plant.step(u)
    return out


def force_loop_radius(
    mass_kg: float,
    k_env_n_m: float,
    cfg: HybridConfig,
    kf: ForceKalmanConfig | None,
    c_env_n_s_m: float = 0.0,
) -> float:
    """Spectral radius of the linearised 1 kHz loop along a force axis: the mass on a contact
    spring k_env, its force through the steady-state Kalman filter (none if ``kf`` is None),
    the PI u = K_fp e + K_fi ∫e − D_f ż, e = −f (deviations from f_d), in the order of
    :func:`run_hybrid`; the contact may be damped (f = k_env z + c_env ż). Below 1 is stable.
    State [z, ż, f̂, ḟ̂, K_fi∫e]."""
    dt = DT
    e = np.eye(5)
    f = k_env_n_m * e[0] + c_env_n_s_m * e[1]  # the measured force, f = k_env z + c_env ż
    if kf is None:
        f_hat, rate = f, np.zeros(5)
    else:
        _, (k_f, k_r) = steady_state(ForceKalmanConfig(kf.q_n2_s3, kf.r_n, dt))
        f_pred = e[2] + dt * e[3]
        f_hat, rate = f_pred + k_f * (f - f_pred), e[3] + k_r * (f - f_pred)
    integral = e[4] - cfg.k_fi * dt * f_hat
    u = -cfg.k_fp * f_hat + integral - cfg.d_f_n_s_m * e[1]
    zd = e[1] + (u - f) / mass_kg * dt
    a = np.stack([e[0] + dt * zd, zd, f_hat, rate, integral])
    return float(np.max(np.abs(np.linalg.eigvals(a))))
