"""The scripted, physically coupled human operator holding the teacher robot's handle.

During a skill's demo the hand is a spring-damper in x-y towards the demonstrated shape and presses
with the demonstrated normal force ``fz`` in z (P1 §3.3: it keeps doing so as the robot gains
autonomy, so a wrongly learned skill is felt as resistance). At the start of each demo it grasps the
handle where it is and blends to the shape over ``approach_s``; during hands-off it lets go.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from common.errors import ConfigError
from common.jit import kernel
from common.scenario import Scenario, SkillSpec


def _is_real(v: object) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class OperatorConfig:
    """Scripted operator settings."""

    approach_s: float = 1.0  # s, blend from the grasp point to the shape (and force from 0)
    z_damping: float | None = None  # N s/m on the handle's vertical velocity; None: scenario's
    # A hand presses with fz, but it does not follow a handle that gives way further than its
    # reach: beyond reach_m of vertical travel from where it grasped the handle the arm stiffens
    # (reach_stiffness, N/m). Never reached in a demonstration on a LAN (the handle moves by the
    # sponge's few mm); over a long delay the handle would otherwise fall until the remote
    # contact is felt a round trip later.
    reach_m: float = 0.1
    reach_stiffness: float = 1000.0
    # A person watches the handle and corrects their hand until it draws the shape: the hand's
    # x-y target is the shape plus a periodic correction, adapted from the handle's error at
    # each harmonic of the shape with a time constant of this many periods (0: no correction),
    # through their sense of the handle (a mass of handle_mass_kg on their hand's spring and
    # damper: the correction needed is the error divided by that response, which turns by
    # more than 90° above the hand's resonance, where a plain correction would grow).
    # Without it the hand on the 8 kg handle (an operator of 300-1000 N/m) draws the shape
    # up to 25% too large at 3.5 rad/s, and the student learns that.
    correct_periods: float = 2.0
    handle_mass_kg: float = 8.0  # the teacher's shaped apparent mass (ShapingConfig)

    def __post_init__(self) -> None:
        if not (_is_real(self.approach_s) and self.approach_s >= 0.0):
            raise ConfigError(
                f"operator.approach_s: must be a number >= 0 s, got {self.approach_s!r}"
            )
        if not (_is_real(self.reach_m) and self.reach_m > 0.0):
            raise ConfigError(f"operator.reach_m: must be a number > 0 m, got {self.reach_m!r}")
        if not (_is_real(self.reach_stiffness) and 0.0 <= self.reach_stiffness <= 1e5):
            raise ConfigError(
                "operator.reach_stiffness: must be a number in [0, 1e5] N/m, got "
                f"{self.reach_stiffness!r}"
            )
        if not (_is_real(self.correct_periods) and 0.0 <= self.correct_periods <= 100.0):
            raise ConfigError(
                "operator.correct_periods: must be a number in [0, 100], got "
                f"{self.correct_periods!r}"
            )
        if not (_is_real(self.handle_mass_kg) and 0.1 <= self.handle_mass_kg <= 100.0):
            raise ConfigError(
                "operator.handle_mass_kg: must be a number in [0.1, 100] kg, got "
                f"{self.handle_mass_kg!r}"
            )
        zd = self.z_damping
        if zd is not None and not (_is_real(zd) and 0.0 <= zd <= 1e3):
            raise ConfigError(
                f"operator.z_damping: must be None or a number in [0, 1000] N s/m, got {zd!r}"
            )


class OperatorOutput(NamedTuple):
    """What the hand does at one tick."""

    f_h: np.ndarray  # (3,) N, force of the hand on the TR end-effector, base frame
    x_hand: np.ndarray  # (3,) m, where the hand wants the handle (z = current handle z)
    skill: int  # index of the current skill, -1 before the start or after the end
    theta: float  # rad, demonstrated phase ω (t − t_start); 0 outside the scenario
    hands_on: bool  # the hand holds the handle (demo window)


def smoothstep(s: float) -> tuple[float, float]:
    """C1 weight w = 3s² − 2s³ on s clipped to [0, 1], and dw/ds."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


class _Shape(NamedTuple):
    """One skill's Fourier coefficients, rows x, y, fz."""

    k: np.ndarray  # (n,) harmonic numbers 1..n
    mean: np.ndarray  # (3,)
    cos: np.ndarray  # (3, n)
    sin: np.ndarray  # (3, n)

    @classmethod
    def of(cls, skill: SkillSpec) -> _Shape:
        mean, cos, sin = (np.ascontiguousarray(a, dtype=float) for a in skill.coefficients())
        return cls(np.arange(1.0, cos.shape[1] + 1.0), mean, cos, sin)


class ScriptedOperator:
    """The scripted hand, stepped at the station rate; its only state is the current grasp point."""

    def __init__(self, scenario: Scenario, cfg: OperatorConfig | None = None):
        cfg = cfg if cfg is not None else OperatorConfig()
        for i, skill in enumerate(scenario.skills):
            if cfg.approach_s > skill.demo_s:
                raise ConfigError(
                    f"operator.approach_s: must not exceed skill[{i}] ({skill.name}) demo of "
                    f"{skill.demo_s:g} s, got {cfg.approach_s!r}"
                )
        self.scenario = scenario
        self.cfg = cfg
        self.stiffness = scenario.operator.stiffness  # N/m
        self.damping = scenario.operator.damping  # N s/m
        self.z_damping = scenario.operator.damping if cfg.z_damping is None else cfg.z_damping
        self._center = np.array(scenario.center, dtype=float)
        self._shapes = [_Shape.of(skill) for skill in scenario.skills]
        self._windows = [(s.t_start, s.t_hands_off, s.t_end) for s in scenario.skills]
        self._grasp_skill = -1
        self._x_grasp = (0.0, 0.0)
        self._z_grasp = 0.0
        self._corr = np.zeros((2, 2, MAX_CORRECTED))  # x, y rows: cos, sin of harmonics 1..
        self._corr_value, self._corr_rate = np.zeros(2), np.zeros(2)
        self._t_last = 0.0

    def _locate(self, t: float) -> int:
        for i, (t0, _, t1) in enumerate(self._windows):
            if t0 <= t < t1:
                return i
        return -1

    def step(self, t: float, x_t: np.ndarray, xd_t: np.ndarray) -> OperatorOutput:
        """The hand's force on the TR at time ``t`` given the handle position and velocity (3,)."""
        i = self._locate(t)
        if i < 0:
            return OperatorOutput(np.zeros(3), np.array(x_t, dtype=float), -1, 0.0, False)
        skill = self.scenario.skills[i]
        dt = min(max(t - self._t_last, 0.0), 0.05)  # since the last step (0 at a jump)
        self._t_last = t
        theta = skill.omega * (t - skill.t_start)
        if t >= skill.t_hands_off:
            return OperatorOutput(np.zeros(3), np.array(x_t, dtype=float), i, theta, False)
        if self._grasp_skill != i:  # first tick of this demo: grasp the handle where it is
            self._grasp_skill = i
            self._x_grasp = (float(x_t[0]), float(x_t[1]))
            self._z_grasp = float(x_t[2])
            self._corr[:] = 0.0
        shape = self._shapes[i]
        value, rate = np.empty(3), np.empty(3)  # x, y offsets and fz; their rates d/dt
        fourier(theta, skill.omega, shape.k, shape.mean, shape.cos, shape.sin, value, rate)
        (vx, vy, fz), (rx, ry, _) = value.tolist(), rate.tolist()
        tx, ty = self._center[0] + vx, self._center[1] + vy
        if self.cfg.approach_s > 0.0:
            w, dw_ds = smoothstep((t - skill.t_start) / self.cfg.approach_s)
            w_rate = dw_ds / self.cfg.approach_s
        else:
            w, w_rate = 1.0, 0.0
        (px, py, pz), (vhx, vhy, vhz) = x_t.tolist(), xd_t.tolist()
        if self.cfg.correct_periods > 0.0 and w >= 1.0:  # watching the handle, correcting
            gain = skill.omega / (math.pi * self.cfg.correct_periods) * dt
            hand = (self.stiffness, self.damping, self.cfg.handle_mass_kg)
            correct(
                theta, skill.omega, tx - px, ty - py, gain, min(len(shape.k), MAX_CORRECTED),
                *hand, self._corr, self._corr_value, self._corr_rate,
            )  # fmt: skip
            (cx, cy), (crx, cry) = self._corr_value.tolist(), self._corr_rate.tolist()
            tx, ty, rx, ry = tx + cx, ty + cy, rx + crx, ry + cry
        gx, gy = self._x_grasp
        x_hand = ((1.0 - w) * gx + w * tx, (1.0 - w) * gy + w * ty)
        xd_hand = (w * rx + w_rate * (tx - gx), w * ry + w_rate * (ty - gy))
        k, d = self.stiffness, self.damping
        f_z = w * (fz - self.z_damping * vhz)
        travel = pz - self._z_grasp  # the arm's reach: stiff beyond ± reach_m
        if abs(travel) > self.cfg.reach_m:
            f_z -= self.cfg.reach_stiffness * (travel - math.copysign(self.cfg.reach_m, travel))
        f_h = np.array(
            [
                k * (x_hand[0] - px) + d * (xd_hand[0] - vhx),
                k * (x_hand[1] - py) + d * (xd_hand[1] - vhy),
                f_z,
            ]
        )
        return OperatorOutput(f_h, np.array([x_hand[0], x_hand[1], pz]), i, theta, True)


MAX_CORRECTED = 4  # harmonics of the shape the hand corrects


@kernel("void(f8, f8, f8, f8, f8, i8, f8, f8, f8, f8[:, :, ::1], f8[::1], f8[::1])")
def correct(theta, omega, e_x, e_y, gain, n, k_h, d_h, m_h, corr, value, rate):
    """The hand's periodic correction c = Σ a_k cos kθ + b_k sin kθ per axis, C_k = a_k − j b_k
    updated by C_k += gain · E_k / G_k: E_k = 2 e (cos kθ − j sin kθ) the handle's error at
    harmonic k, G_k = (K + jkωD) / (K − m (kω)² + jkωD) the handle's response to the hand (a
    Newton step of least mean squares: it converges whatever G's phase); then its value and
    rate d/dt into ``value``, ``rate`` (x, y)."""
    for r in range(2):
        e = e_x if r == 0 else e_y
        v = 0.0
        dv = 0.0
        for j in range(n):
            k = j + 1.0
            c, s = math.cos(k * theta), math.sin(k * theta)
            w = k * omega
            num = complex(k_h, w * d_h)
            g = num / complex(k_h - m_h * w * w, w * d_h)
            step = gain * complex(e * c, -e * s) / g
            corr[r, 0, j] += step.real
            corr[r, 1, j] -= step.imag
            v += corr[r, 0, j] * c + corr[r, 1, j] * s
            dv += k * (corr[r, 1, j] * c - corr[r, 0, j] * s)
        value[r] = v
        rate[r] = omega * dv


@kernel("void(f8, f8, f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1])")
def fourier(theta, omega, k, mean, cos, sin, value, rate):
    """value = mean + Σ_k cos_k cos kθ + sin_k sin kθ per row, and its rate d/dt at θ̇ = ω."""
    for r in range(mean.shape[0]):
        v = mean[r]
        dv = 0.0
        for j in range(k.shape[0]):
            c, s = math.cos(k[j] * theta), math.sin(k[j] * theta)
            v += cos[r, j] * c + sin[r, j] * s
            dv += k[j] * (sin[r, j] * c - cos[r, j] * s)
        value[r] = v
        rate[r] = omega * dv
