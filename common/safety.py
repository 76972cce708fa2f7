"""Safety reflexes of one arm, in the spirit of libfranka's reflexes and
ros2_control's limits: a workspace box around the station's workspace centre, a Cartesian
speed limit, a force limit (collision threshold) and the joints' position, velocity and torque
limits. Pure: the arm's state in, the weight of the compliant hold out.

A crossing moves the arm to a compliant hold of the pose where it crossed (brought inside the
box), with no force feed-forward, for ``hold_s``; a torque clamped to a joint's limit is
counted but holds nothing (the motors cannot exceed it, and a fast demonstration meets it in
passing: holding there, with the operator's hand still pulling, set off a chain of holds);
once no limit has been crossed for that long the station's own command ramps back in over
``resume_s``. Each limit's crossings are counted
(a crossing is a tick past the limit after a tick within it) with the station time of the
first. The station decides what its force is: the student's sensed contact force, the force
the teacher's handle renders onto the operator's hand.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np

from common.jit import kernel
from common.panda import DQ_MAX_RAD_S
from common.task_control import Gains

log = logging.getLogger(__name__)

LIMITS = ("workspace", "speed", "descent", "force", "joint_position", "joint_velocity", "torque")
HOLDS = 63  # the limits whose crossing holds the arm (bits of LIMITS): all but the torque


@dataclass(frozen=True)
class SafetyConfig:
    """The ``[safety]`` table of a station."""

    enabled: bool = True
    # the box, from the station's workspace centre (m): ±25 cm across the table keeps it inside
    # the 0.5 m of the divergence check (its corner is 0.43 m out), twice the envelope's
    # largest amplitude (12 cm); below the centre the table stops the arm first
    box_lo_m: tuple[float, float, float] = (-0.25, -0.25, -0.10)
    box_hi_m: tuple[float, float, float] = (0.25, 0.25, 0.25)
    speed_max_m_s: float = 1.7  # the Panda's own Cartesian translation limit
    # towards the table (−z): a skill moves in the table's plane and presses, its vertical
    # motion is the sponge's few mm (0.06 m/s at the envelope's fastest); an arm coming down
    # faster hits the table, and within the sponge's 2 cm no hold can stop it
    descent_max_m_s: float = 0.25
    # the collision threshold on the sensed force: twice the envelope's largest contact force
    # (20 N mean + 80% swing = 36 N); on an arm whose tool bottoms out below it (the sponge at
    # 60 N) the station lowers it to TOOL_FORCE_FRACTION of that (:func:`tool_limited`)
    force_max_n: float = 80.0
    # the command's push down onto the table: under the 55-60 N at which the sponge bottoms out
    # and the flange meets the table (a 200-500 N impact), 1.4× the envelope's largest force
    press_max_n: float = 50.0
    joint_margin_rad: float = 0.02  # inside the URDF's position limits
    # compliant, and overdamped: it stops a 10 kg arm from 0.25 m/s within 1.3 cm
    hold: Gains = field(default_factory=lambda: Gains(300.0, 200.0))
    # a scenario's skill may ask at most this fraction of a joint's speed limit (common.reach):
    # the hand's lag and overshoot add to it, and a 1:3 figure asking 74% drove the joints
    # past their limits; the paper's skills ask 17-28%
    reach_fraction: float = 0.5
    hold_s: float = 1.0
    resume_s: float = 0.5

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.box_lo_m, float), np.asarray(self.box_hi_m, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < 0.0) or not np.all(hi > 0.0):
            raise ValueError(
                "safety.box_lo_m must be 3 negative and box_hi_m 3 positive offsets (m) from the "
                f"workspace centre, got {list(self.box_lo_m)} and {list(self.box_hi_m)}"
            )
        if not 0.01 <= self.descent_max_m_s <= 1.7:
            raise ValueError(
                f"safety.descent_max_m_s must be in [0.01, 1.7] m/s, got {self.descent_max_m_s}"
            )
        if not 0.05 <= self.speed_max_m_s <= 1.7:
            raise ValueError(
                f"safety.speed_max_m_s must be in [0.05, 1.7] m/s, got {self.speed_max_m_s}"
            )
        if not 5.0 <= self.force_max_n <= 200.0:
            raise ValueError(f"safety.force_max_n must be in [5, 200] N, got {self.force_max_n}")
        if not 5.0 <= self.press_max_n <= 200.0:
            raise ValueError(f"safety.press_max_n must be in [5, 200] N, got {self.press_max_n}")
        if not 0.0 <= self.joint_margin_rad <= 0.5:
            raise ValueError(
                f"safety.joint_margin_rad must be in [0, 0.5], got {self.joint_margin_rad}"
            )
        if not 0.05 <= self.reach_fraction <= 1.0:
            raise ValueError(
                f"safety.reach_fraction must be in [0.05, 1], got {self.reach_fraction}"
            )
        if not 0.0 < self.hold_s <= 10.0 or not 0.0 < self.resume_s <= 10.0:
            raise ValueError(
                f"safety.hold_s and resume_s must be in (0, 10] s, got {self.hold_s}, "
                f"{self.resume_s}"
            )


# the share of a tool's capacity at which the force reflex fires: above it the sponge is within
# a few millimetres of bottoming out, and an arm still moving down then hits the table through
# it (a one-tick 98 N impact in a delayed teleoperation without TDPA)
TOOL_FORCE_FRACTION = 0.9


def tool_limited(cfg: SafetyConfig, capacity_n: float | None) -> SafetyConfig:
    """``cfg`` with the force threshold below the tool's capacity (N; None: no such limit)."""
    if capacity_n is None or cfg.force_max_n <= TOOL_FORCE_FRACTION * capacity_n:
        return cfg
    return replace(cfg, force_max_n=TOOL_FORCE_FRACTION * capacity_n)


_DQ_MAX = np.array(DQ_MAX_RAD_S, dtype=float)


@kernel("i8(in1, in1, in1, in1, in1, b1, f8[::1])")
def crossed(x, xd, f, q, dq, clamped, bounds):
    """Bit i set: limit ``LIMITS[i]`` is crossed. ``bounds``: box lo (3), box hi (3), speed
    max, descent max, force max, joint lo (7), joint hi (7)."""
    out = 0
    for i in range(3):
        if not bounds[i] <= x[i] <= bounds[3 + i]:  # NaN counts as outside
            out |= 1
    if not xd[0] * xd[0] + xd[1] * xd[1] + xd[2] * xd[2] <= bounds[6] * bounds[6]:
        out |= 2
    if not xd[2] >= -bounds[7]:
        out |= 4
    if not f[0] * f[0] + f[1] * f[1] + f[2] * f[2] <= bounds[8] * bounds[8]:
        out |= 8
    for j in range(7):
        if not bounds[9 + j] <= q[j] <= bounds[16 + j]:
            out |= 16
        if not abs(dq[j]) <= _DQ_MAX[j]:
            out |= 32
    if clamped:
        out |= 64
    return out


class Safety:
    """One arm's reflexes: :meth:`step` each tick, then blend the hold in with weight
    :attr:`weight` (1: the hold alone)."""

    def __init__(self, cfg: SafetyConfig, centre, q_lo: np.ndarray, q_hi: np.ndarray) -> None:
        self.cfg = cfg
        c = np.asarray(centre, dtype=float)
        self.box_lo, self.box_hi = c + np.asarray(cfg.box_lo_m), c + np.asarray(cfg.box_hi_m)
        m = cfg.joint_margin_rad
        self._bounds = np.concatenate(
            [
                self.box_lo,
                self.box_hi,
                [cfg.speed_max_m_s, cfg.descent_max_m_s],
                [cfg.force_max_n],
                q_lo + m,
                q_hi - m,
            ]  # fmt: skip
        )
        self.weight = 0.0
        self.x_hold = c.copy()
        self.counts = dict.fromkeys(LIMITS, 0)
        self.first_s: dict[str, float | None] = dict.fromkeys(LIMITS, None)
        self._was = 0  # the limits crossed on the last tick (bits)
        self._calm_s = float("inf")  # time since a limit was last crossed

    def step(self, t: float, dt: float, x, xd, f, q, dq, clamped: bool) -> list[str]:
        """Check the limits at station time ``t`` (``clamped``: the last command's torque was
        clamped to a joint's limit); the limits newly crossed this tick."""
        if not self.cfg.enabled:
            return []
        now = crossed(x, xd, f, q, dq, clamped, self._bounds)
        new = now & ~self._was
        self._was = now
        names = [name for i, name in enumerate(LIMITS) if new >> i & 1] if new else []
        for name in names:
            self.counts[name] += 1
            if self.first_s[name] is None:
                self.first_s[name] = t
        if now & HOLDS:
            if new & HOLDS:  # hold where it crossed, inside the box (NaN: the box's centre)
                held = np.clip(x, self.box_lo + 0.01, self.box_hi - 0.01)
                ok = np.isfinite(held)
                self.x_hold = np.where(ok, held, 0.5 * (self.box_lo + self.box_hi))
            self._calm_s = 0.0
            self.weight = 1.0
            return names
        self._calm_s += dt
        if self.weight > 0.0 and self._calm_s > self.cfg.hold_s:
            self.weight = max(0.0, self.weight - dt / self.cfg.resume_s)
        return names

    def blend(self, u: np.ndarray, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
        """``u`` with the compliant hold blended in (in place): (1 − s) u + s f_hold, and its
        push down onto the table (−z) limited to ``press_max_n``, like an effort limit: a
        controller that asks for more (a stiff spring stretched by a delayed peer) cannot
        drive the tool into the table past it; the crossing itself is seen on the measured
        force. A held arm is let go only to a calm command: while ``u`` asks more than
        ``press_max_n`` the hold goes on (a coupling to a peer far away would otherwise throw
        the arm at the table the moment it resumes)."""
        cfg = self.cfg
        if not cfg.enabled:
            return u
        s = self.weight
        if s > 0.0:
            u0, u1, u2 = u.tolist()
            if u0 * u0 + u1 * u1 + u2 * u2 > cfg.press_max_n * cfg.press_max_n:
                self._calm_s = 0.0
                s = self.weight = 1.0
            g = cfg.hold
            u *= 1.0 - s
            u += s * (g.k_n_m * (self.x_hold - x) - g.d_n_s_m * xd)
        if u[2] < -cfg.press_max_n:
            u[2] = -cfg.press_max_n
        return u

    def summary(self) -> dict:
        """``{limit: {"count", "t_s"}}``, ``t_s`` the first crossing's station time."""
        return {name: {"count": self.counts[name], "t_s": self.first_s[name]} for name in LIMITS}


def log_crossings(role: str, names: list[str], safety: Safety, t: float) -> None:
    """A warning for each limit newly crossed: its first five crossings, then every tenth."""
    for name in names:
        n = safety.counts[name]
        if n <= 5 or n % 10 == 0:
            then = "counted" if name == "torque" else "compliant hold"
            log.warning("%s: %s limit crossed at t = %.2f s (%d so far): %s", role, name, t, n,
                        then)  # fmt: skip


@dataclass(frozen=True)
class ReleaseConfig:
    """The teacher's released-handle brake: when the operator's force on the handle stays below
    ``force_n`` for ``after_s`` the handle is damped, as far as the student does not lead it
    (weight 1 − η), ramping in over ``ramp_s``. At η = 0 the student follows the handle, so the
    brake stops both arms: 80 N s/m stops the two shaped 8 kg arms with a time constant of
    2 m_d / d = 0.2 s, as a hand holding the handle would (its damping is 20-60 N s/m)."""

    force_n: float = 0.5
    after_s: float = 0.05
    ramp_s: float = 0.05
    damping_n_s_m: float = 80.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.force_n <= 5.0:
            raise ValueError(f"release.force_n must be in [0, 5] N, got {self.force_n}")
        if not 0.0 <= self.after_s <= 2.0 or not 0.0 < self.ramp_s <= 2.0:
            raise ValueError(
                f"release.after_s must be in [0, 2] s and ramp_s in (0, 2] s, got "
                f"{self.after_s}, {self.ramp_s}"
            )
        if not 0.0 <= self.damping_n_s_m <= 500.0:
            raise ValueError(
                f"release.damping_n_s_m must be in [0, 500] N s/m, got {self.damping_n_s_m}"
            )


class ReleaseBrake:
    """Damping of a released handle: :meth:`step` each tick gives the damping (N s/m) to apply
    against the handle's velocity."""

    def __init__(self, cfg: ReleaseConfig) -> None:
        self.cfg = cfg
        self._free_s = 0.0  # how long the operator's force has been below the threshold
        self.weight = 0.0
        self.releases = 0

    def step(self, f_h: np.ndarray, eta: float, dt: float) -> float:
        cfg = self.cfg
        f0, f1, f2 = f_h.tolist()
        if f0 * f0 + f1 * f1 + f2 * f2 < cfg.force_n * cfg.force_n:
            if self._free_s <= cfg.after_s < self._free_s + dt:
                self.releases += 1
            self._free_s += dt
        else:
            self._free_s = 0.0
        if self._free_s > cfg.after_s:
            self.weight = min(1.0, self.weight + dt / cfg.ramp_s)
        else:
            self.weight = 0.0
        return self.weight * (1.0 - min(max(eta, 0.0), 1.0)) * cfg.damping_n_s_m
