"""The force part u_f,s of the student's unified force/impedance controller, P1 (5), (7).

u_f = f_ref + k_p f̃ + k_i ∫f̃ dt + k_d df̃/dt with f̃ = f_ref − f_ext, on the force-controlled
axes only. Sign convention (that of P1 (7), (17) and of ``Robot.contact_force``): f_ext and f_ref
are forces the tool applies TO the environment (pressing down on the table is −z), and a task
force u pushes the tool with u, so in steady state u_z = f_ref,z presses with |f_ref,z|.

Pure numpy. Passivity is not this module's business: :class:`student_station.tank.EnergyTank`
scales the command, and the caller feeds the tank's scale back through ``integrate`` so that the
integral does not wind up while the tank (or the autonomy level η) holds the force back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.jit import kernel


@dataclass(frozen=True)
class ForceControlConfig:
    """Gains and filters of the force PID, P1 (7).

    Defaults measured on the simulated SR (0.4 N force noise;
    ``tests/test_energy_tank_contact.py``). A PI force loop on the robot's mass m
    against a contact spring k_env in parallel with the impedance (K, D) is stable for
    k_i < D (1 + k_p + K/k_env)/m (Routh): 50-80 /s at k_p = 2 on the 2 kN/m sponge
    (D = 110 N s/m with the sponge's damper, m = 5-8 kg at the table); 80 /s does chatter.
    The proportional and derivative gains only stiffen or damp the contact: up to k_p = 100
    and k_d = 2 s no instability was found, only more noise in the command (k_p · 0.4 N).
    """

    # N/N: with k_i = 20, a 5 N step on a 250 N/m contact settles (±0.3 N) in 0.95 s; the
    # sponge's −20…−4 N at 3.5 rad/s with the impedance pulling towards the surface is
    # tracked within 0.8 N rms (0.05 N with the learned, force-consistent z reference);
    # 0.8 N of noise reaches the command.
    k_p: float = 2.0
    # 1/s: a quarter to a third of the Routh bound above.
    k_i: float = 20.0
    # s: no gain from it on these contacts, only noise (250 N/m, k_p = 2, k_i = 10: force
    # ripple 0.08 N rms at k_d = 0.5 s and 0.6 N at 2 s, against 0.01 N at k_d = 0).
    k_d: float = 0.0
    # Force-controlled directions. P1 §4.1 controls the normal force (z); the x-y f_ref is the
    # sliding friction the SR met and is not force-controlled (its axes return 0).
    axes: tuple[bool, bool, bool] = (False, False, True)
    integral_limit_n: float = 20.0  # clamp of the integral term k_i ∫f̃ dt (anti-windup)
    derivative_cutoff_hz: float = 20.0  # first-order low-pass on df̃/dt

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k_p) and 0.0 <= self.k_p <= 100.0):
            raise ValueError(f"k_p must be in [0, 100] N/N, got {self.k_p}")
        if not (math.isfinite(self.k_i) and 0.0 <= self.k_i <= 1000.0):
            raise ValueError(f"k_i must be in [0, 1000] 1/s, got {self.k_i}")
        if not (math.isfinite(self.k_d) and 0.0 <= self.k_d <= 10.0):
            raise ValueError(f"k_d must be in [0, 10] s, got {self.k_d}")
        if len(self.axes) != 3 or not all(isinstance(a, bool) for a in self.axes):
            raise ValueError(f"axes must be three booleans (x, y, z), got {self.axes!r}")
        if not (math.isfinite(self.integral_limit_n) and 0.0 <= self.integral_limit_n <= 200.0):
            raise ValueError(f"integral_limit_n must be in [0, 200] N, got {self.integral_limit_n}")
        if not (
            math.isfinite(self.derivative_cutoff_hz) and 0.1 <= self.derivative_cutoff_hz <= 500.0
        ):
            raise ValueError(
                f"derivative_cutoff_hz must be in [0.1, 500] Hz, got {self.derivative_cutoff_hz}"
            )


class ForcePID:
    """Force PID with feed-forward, P1 (7), with a clamped integral and a filtered derivative."""

    def __init__(self, cfg: ForceControlConfig) -> None:
        self.cfg = cfg
        self._mask = np.array(cfg.axes, dtype=float)
        self._tau_d = 1.0 / (2.0 * math.pi * cfg.derivative_cutoff_hz)
        self.integral = np.zeros(3)  # the integral term k_i ∫f̃ dt (N), clamped
        self.derivative = np.zeros(3)  # low-passed df̃/dt (N/s)
        self._e_prev = np.zeros(3)
        self._started = False
        self._gains = np.array([cfg.k_p, cfg.k_i, cfg.k_d, cfg.integral_limit_n, self._tau_d])

    def reset(self) -> None:
        """Forget the integral and the derivative's history (e.g. on contact loss or a mode
        change)."""
        self.integral[:] = 0.0
        self.derivative[:] = 0.0
        self._e_prev[:] = 0.0
        self._started = False

    def step(
        self, f_ref: np.ndarray, f_ext: np.ndarray, dt: float, integrate: float = 1.0
    ) -> np.ndarray:
        """u_f (3,) for this tick, P1 (7); zero on the axes that are not force-controlled.

        ``integrate`` in [0, 1] scales this tick's integrator update (0 freezes it): pass the
        energy tank's last scale times η so the integral does not wind up while the command is
        held back.
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        if not 0.0 <= integrate <= 1.0:
            raise ValueError(f"integrate must be in [0, 1], got {integrate}")
        u = np.empty(3)
        pid_step(
            np.asarray(f_ref, dtype=float),
            np.asarray(f_ext, dtype=float),
            dt,
            integrate,
            self._started,
            self._mask,
            self._gains,
            self.integral,
            self.derivative,
            self._e_prev,
            u,
        )
        self._started = True
        return u


@kernel("void(in1, in1, f8, f8, b1, f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])")
def pid_step(f_ref, f_ext, dt, integrate, started, mask, gains, integral, derivative, e_prev, u):
    """u = f_ref + k_p f̃ + k_i ∫f̃ dt + k_d df̃/dt on the masked axes, f̃ = f_ref − f_ext
    (P1 (7)); the integral clamped, df̃/dt low-passed (backward Euler of τ ḋ + d = ė)."""
    k_p, k_i, k_d, limit, tau_d = gains[0], gains[1], gains[2], gains[3], gains[4]
    for i in range(3):
        e = (f_ref[i] - f_ext[i]) * mask[i]
        if k_i > 0.0:
            integral[i] = min(max(integral[i] + (integrate * k_i * dt) * e, -limit), limit)
        if started:
            derivative[i] += (dt / (dt + tau_d)) * ((e - e_prev[i]) / dt - derivative[i])
        e_prev[i] = e
        u[i] = (f_ref[i] + k_p * e + integral[i] + k_d * derivative[i]) * mask[i]
