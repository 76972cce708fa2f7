"""An energy tank that keeps the student's force controller passive (P1 §3.1, refs [28], [29]).

The force part u_f of the unified force/impedance controller (P1 (5), (7)) is not passive by
itself: it may inject energy into the robot and its environment. As in Schindlbeck & Haddadin
(ICRA 2015, "task-energy tanks", P1 ref [28]) and Shahriari et al. (ACC 2018, P1 ref [29]), the
power it injects, P = u_fᵀ ẋ, is drawn from a virtual tank; the tank is refilled with the power
the impedance damper dissipates (ẋ̃ᵀ D ẋ̃, while the tank is below its upper limit) and with any
energy the force controller gets back (P < 0). When the tank runs low the command is scaled
down, so the force controller can never supply more than the tank holds: the controlled robot
stays passive, and a misbehaving force loop is capped at the tank's budget.

The level is the tank's energy T itself (Schindlbeck & Haddadin's T = ½ x_t², without the
state x_t that would be singular at T = 0). Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TankConfig:
    """Energy budget of the force controller (J).

    Sized on the simulated SR pressing its 2 kN/m sponge with periodic normal forces of
    −20…−4 N at 1-3.5 rad/s while sliding on an 8 cm circle (4-minute runs, default force
    PID, impedance 2 kN/m, 100 N s/m): building a −20 N contact against the sponge and a
    2 kN/m impedance spring costs task_energy_j(20, 2000, 2000) = 0.2 J; in the periodic run
    the level swings by 0.19 J per period at 1 rad/s (drawn on loading, returned on
    unloading) and does not drift down (+0.04 J in 4 min at 1 rad/s; at 3.5 rad/s the
    damper's refill fills the tank). With a reference z consistent with the force (the
    learned one) the swing is smaller still.
    """

    enabled: bool = True
    # Start with the working swing (0.2 J) and the band (0.2 J) above e_min, three times over.
    e_init_j: float = 1.0
    # Refilling stops above this (σ = 0). It is also what caps a misbehaving force
    # controller: at no time can it have more than e_max − e_min = 1.4 J to inject (a
    # 2 kN/m sponge compressed 37 mm, or the ~5 kg tool mass at 0.7 m/s); beyond that it is
    # held to the damper's refill rate.
    e_max_j: float = 1.5
    # The force controller may never draw the tank below this reserve; > 0 so that a tank
    # at its limit is told apart from an empty one (and from rounding) in the reports.
    e_min_j: float = 0.1
    # Above e_min the command is scaled down smoothly over this band (smoothstep): one
    # full-force contact's worth, so the force fades over the last contact it can pay for.
    band_j: float = 0.2

    def __post_init__(self) -> None:
        for name in ("e_init_j", "e_max_j", "e_min_j", "band_j"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number of J, got {value!r}")
        if not self.e_min_j >= 0.0:
            raise ValueError(f"e_min_j must be >= 0 J, got {self.e_min_j}")
        if not self.e_max_j > self.e_min_j:
            raise ValueError(f"e_max_j must be > e_min_j ({self.e_min_j} J), got {self.e_max_j}")
        if not self.e_min_j <= self.e_init_j <= self.e_max_j:
            raise ValueError(
                f"e_init_j must be in [e_min_j, e_max_j] = [{self.e_min_j}, {self.e_max_j}] J, "
                f"got {self.e_init_j}"
            )
        if not 0.0 < self.band_j <= self.e_max_j - self.e_min_j:
            raise ValueError(
                f"band_j must be in (0, e_max_j - e_min_j] = (0, {self.e_max_j - self.e_min_j}]"
                f" J, got {self.band_j}"
            )


def smoothstep(t: float) -> float:
    """3t² − 2t³ on [0, 1], clamped outside: 0 at 0, 1 at 1, flat at both ends."""
    if t <= 0.0:
        return 0.0
    if t >= 1.0:
        return 1.0
    return t * t * (3.0 - 2.0 * t)


class EnergyTank:
    """The force controller's energy tank; :meth:`step` once per control tick."""

    def __init__(self, cfg: TankConfig) -> None:
        self.cfg = cfg
        self.level_j = float(cfg.e_init_j)
        self.min_level_j = self.level_j
        self.drawn_j = 0.0  # energy the (scaled) force controller injected, P > 0
        self.returned_j = 0.0  # energy the force controller got back, P < 0
        self.refilled_j = 0.0  # energy recycled from the impedance damper
        self.discarded_j = 0.0  # energy thrown away at the upper limit e_max
        self.overdraft_j = 0.0  # settled work beyond the tick's reservation, at e_min (tiny)
        self.limited_ticks = 0  # ticks whose command was scaled below 1
        self.ticks = 0
        self._u_prev = (0.0, 0.0, 0.0)  # the command applied over the last tick
        self._xd_prev = (0.0, 0.0, 0.0)
        self._reserved = 0.0  # energy set aside for it at its start

    @property
    def pending_j(self) -> float:
        """Energy reserved for the last command, settled at the next :meth:`step`."""
        return self._reserved

    def step(
        self,
        u_f: np.ndarray,
        xd: np.ndarray,
        dissipated_w: float,
        dt: float,
        mobility: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float]:
        """Scale the force command ``u_f`` (3,) by the tank's budget and update the level.

        Schindlbeck & Haddadin (2015) tank, Ṫ = σ ẋ̃ᵀDẋ̃ − s u_fᵀẋ (σ = 1 below e_max), in
        discrete time for a command held over the tick (ZOH):

        * the work of the last tick's command is settled with the velocity now known,
          W = s u_fᵀ(ẋ_prev + ẋ)/2 dt (exact under constant acceleration);
        * this tick's command is given the reservation E(s) = s P dt + ½ s² u_fᵀΛ⁻¹u_f dt²,
          P = u_fᵀẋ the power at the tick's start. The second term (only with ``mobility`` Λ⁻¹,
          (3, 3)) is the work of the force on the velocity it itself adds during the tick:
          without it a command switched on at ẋ ≈ 0 looks free, and the damper's refill then
          lets a tank held at e_min creep the force up (measured: 5 N on 250 N/m in 12 s).

        s = 1 when the command returns energy (E(1) <= 0); while it draws, s is a smoothstep of
        the level over the band above e_min, cut so that E(s) fits in level − e_min exactly.
        The settlement can exceed the reservation only by the second-order work of the other
        forces along u_f; at e_min that remainder is not charged but counted (``overdraft_j``),
        so the level never goes below e_min. Returns (s u_f, s). With ``enabled=False`` u_f
        passes unchanged and the level is still accounted (it may then go negative: the
        energy the unpassivated controller injected).
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        if not dissipated_w >= 0.0:
            raise ValueError(f"dissipated_w must be >= 0 W, got {dissipated_w}")
        cfg = self.cfg
        # three numbers each: plain floats (numpy costs more per call than this arithmetic)
        u = np.asarray(u_f, dtype=float).tolist()
        v = np.asarray(xd, dtype=float).tolist()
        self._settle(v, dt)
        self._refill(dissipated_w * dt)
        a, b = _reservation(u, v, mobility, dt)
        scale = 1.0
        if not (math.isfinite(a) and math.isfinite(b)):
            # nothing is known of the energy it would inject: hold it back
            scale, a, b = (0.0, 0.0, 0.0) if cfg.enabled else (1.0, 0.0, 0.0)
        elif cfg.enabled and a + b > 0.0:
            spare = max(self.level_j - cfg.e_min_j, 0.0)
            scale = smoothstep(spare / cfg.band_j)
            if a * scale * scale + b * scale > spare:  # the exact discrete budget of this tick
                scale = _largest_root(a, b, spare)
        self._reserved = max(a * scale * scale + b * scale, 0.0)
        self.level_j -= self._reserved
        if cfg.enabled and self.level_j < cfg.e_min_j:  # rounding of the root only
            self.level_j = cfg.e_min_j
        self.min_level_j = min(self.min_level_j, self.level_j)
        self.ticks += 1
        if scale < 1.0:
            self.limited_ticks += 1
        out = [c * scale for c in u] if scale != 1.0 else u
        finite = all(map(math.isfinite, out))
        if not finite and cfg.enabled:
            out = [0.0, 0.0, 0.0]
        self._u_prev = tuple(out) if finite or cfg.enabled else (0.0, 0.0, 0.0)
        self._xd_prev = tuple(v) if all(map(math.isfinite, v)) else (0.0, 0.0, 0.0)
        return np.array(out), scale

    def _refill(self, energy_j: float) -> None:
        """σ: the damper's dissipation back into the tank, up to e_max (the rest discarded)."""
        cfg = self.cfg
        if self.level_j < cfg.e_max_j:
            self.level_j += energy_j
            self.refilled_j += energy_j
            if self.level_j > cfg.e_max_j:
                self.discarded_j += self.level_j - cfg.e_max_j
                self.level_j = cfg.e_max_j

    def _settle(self, xd: list[float], dt: float) -> None:
        """Replace the last tick's reservation by the work its command really did."""
        u, v0 = self._u_prev, self._xd_prev
        work = 0.5 * (u[0] * (v0[0] + xd[0]) + u[1] * (v0[1] + xd[1]) + u[2] * (v0[2] + xd[2])) * dt
        if not math.isfinite(work):
            work = self._reserved
        if work > 0.0:
            self.drawn_j += work
        else:
            self.returned_j -= work
        self.level_j += self._reserved - work
        self._reserved = 0.0
        cfg = self.cfg
        if self.level_j > cfg.e_max_j:
            self.discarded_j += self.level_j - cfg.e_max_j
            self.level_j = cfg.e_max_j
        elif cfg.enabled and self.level_j < cfg.e_min_j:
            self.overdraft_j += cfg.e_min_j - self.level_j
            self.level_j = cfg.e_min_j
        self.min_level_j = min(self.min_level_j, self.level_j)

    def state(self) -> dict:
        """The tank's figures for reports (J, and the fraction of ticks it limited the force)."""
        return {
            "enabled": self.cfg.enabled,
            "level_j": self.level_j,
            "min_level_j": self.min_level_j,
            "drawn_j": self.drawn_j,
            "returned_j": self.returned_j,
            "refilled_j": self.refilled_j,
            "discarded_j": self.discarded_j,
            "overdraft_j": self.overdraft_j,
            "limited_fraction": self.limited_ticks / self.ticks if self.ticks else 0.0,
        }


def _largest_root(a: float, b: float, spare: float) -> float:
    """The largest s in [0, 1] with a s² + b s <= spare (a >= 0, spare >= 0, a + b > spare)."""
    if a <= 0.0:
        return spare / b  # b > spare >= 0 here
    # positive root of a s² + b s − spare = 0, in the cancellation-free form
    disc = math.sqrt(b * b + 4.0 * a * spare)
    s = (2.0 * spare) / (b + disc) if b >= 0.0 else (disc - b) / (2.0 * a)
    return min(max(s, 0.0), 1.0)


def task_energy_j(f_d: float, k_env: float, k_imp: float = 0.0) -> float:
    """Energy the force controller must supply to build a contact force ``f_d`` (N) against an
    environment spring ``k_env`` (N/m) with an impedance spring ``k_imp`` (N/m) in the same
    direction (Schindlbeck & Haddadin 2015, the tank's initial energy for force regulation).

    Quasi-statically, at penetration δ the controller pushes with (k_env + k_imp) δ up to
    δ = f_d/k_env, so it supplies ∫₀^δ (k_env + k_imp) s ds = ½ f_d²/k_env + ½ k_imp (f_d/k_env)².
    """
    if not k_env > 0.0:
        raise ValueError(f"k_env must be > 0 N/m, got {k_env}")
    if not k_imp >= 0.0:
        raise ValueError(f"k_imp must be >= 0 N/m, got {k_imp}")
    delta = f_d / k_env
    return 0.5 * f_d * delta + 0.5 * k_imp * delta * delta


def _reservation(u: list[float], v: list[float], mobility, dt: float) -> tuple[float, float]:
    """(a, b) of the reservation E(s) = a s² + b s of a command ``u`` held over ``dt`` from
    the velocity ``v``: b = u·v dt, a = ½ uᵀΛ⁻¹u dt² (0 without ``mobility`` Λ⁻¹)."""
    b = (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) * dt
    a = 0.0
    if mobility is not None:
        m = np.asarray(mobility, dtype=float).tolist()
        a = sum(u[i] * m[i][j] * u[j] for i in range(3) for j in range(3))
        a *= 0.5 * dt * dt
    return a, b
