"""Autonomy allocation: the level η ∈ [0, 1] from operator intention and learning confidence,
P1 (18)-(21), pure (state and dt in, η out).

η = 0: the SR follows the TR (the human leads); η = 1: the SR runs the learned skill and the TR
follows it. η rises while the operator applies little force and the learned reference matches what
the SR does, and falls as soon as the operator pushes (intention to teach) or the errors grow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from common.jit import kernel


@dataclass(frozen=True)
class AutonomyConfig:
    """P1 Table 2 and §6.1.1."""

    lambda_1: float = 25.0  # N, operator force at which the human takes the lead (20)
    lambda_2: float = 0.04  # m, tolerance on the oscillators' motion error e_m (21)
    lambda_3: float = 0.06  # m, tolerance on the motion tracking error x_ref − x_s (21)
    lambda_4: float = 5.0  # N, tolerance on the force tracking error f_ref − f_ext (21)
    # Relative distance of Ω from its mean over the last period tolerated while the human leads.
    # Not in P1: its §6.1.1 calls λ2 the tolerance to the learning error in *frequency*, but
    # e_m, the oscillators' fit error, stays small while Ω still wanders (a figure-eight's Ω
    # swung ±3% period to period with e_m at a few mm), and a skill taken over then is frozen
    # at a wrong Ω and drifts out of phase. Weighted by (1 − η) like the e_m term.
    lambda_omega: float = 0.02
    rho: float = 0.8  # smoothness of the transitions (19)
    epsilon: float = 0.01  # keeps η from sticking at 0 (19)
    eta0: float = 0.0  # η at start

    def __post_init__(self) -> None:
        for name in ("lambda_1", "lambda_2", "lambda_3", "lambda_4", "lambda_omega", "rho"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0.0):
                raise ValueError(f"autonomy.{name} must be a finite number > 0, got {v!r}")
        if not 0.0 < self.epsilon <= 1.0:
            raise ValueError(f"autonomy.epsilon must be in (0, 1], got {self.epsilon!r}")
        if not 0.0 <= self.eta0 <= 1.0:
            raise ValueError(f"autonomy.eta0 must be in [0, 1], got {self.eta0!r}")


class AutonomyTerms(NamedTuple):
    """What moved η at one tick (for the trace and the dashboard)."""

    eta: float
    I_h: float  # operator intention, (20)
    I_s: float  # learning (un)confidence, (21)


def intention(f_d: np.ndarray, cfg: AutonomyConfig) -> float:
    """I_h = (‖f_d,s‖ / λ1)³, P1 (20): f_d,s is the operator's force on the TR."""
    return _intention(np.asarray(f_d, dtype=float), cfg.lambda_1)


def unconfidence(
    eta: float,
    e_m: np.ndarray,
    x_err: np.ndarray,
    f_err: np.ndarray,
    cfg: AutonomyConfig,
    omega_settle: float = 0.0,
) -> float:
    """I_s, P1 (21): oscillator error (weighted by 1 − η), motion and force tracking errors;
    plus ((1 − η) δΩ/λ_Ω)² for a frequency that has not settled (see ``lambda_omega``)."""
    zero = np.zeros(3)
    e_m, x_err, f_err = (np.asarray(a, dtype=float) for a in (e_m, x_err, f_err))
    return _unconfidence(eta, e_m, x_err, zero, f_err, zero, omega_settle, _lambdas(cfg))


def _lambdas(cfg: AutonomyConfig) -> np.ndarray:
    return np.array([cfg.lambda_2, cfg.lambda_3, cfg.lambda_4, cfg.lambda_omega])


@kernel("f8(in1, f8)")
def _intention(f_d, lambda_1):
    return (math.sqrt(f_d[0] ** 2 + f_d[1] ** 2 + f_d[2] ** 2) / lambda_1) ** 3


@kernel("f8(f8, in1, in1, in1, in1, in1, f8, f8[::1])")
def _unconfidence(eta, e_m, x_ref, x, f_ref, f_ext, omega_settle, lambdas):
    """I_s of P1 (21) (and the frequency term) with x_err = x_ref − x, f_err = f_ref − f_ext;
    ``lambdas``: λ2, λ3, λ4, λ_Ω."""
    em = ex = ef = 0.0
    for i in range(3):
        em += e_m[i] ** 2
        ex += (x_ref[i] - x[i]) ** 2
        ef += (f_ref[i] - f_ext[i]) ** 2
    a = (1.0 - eta) * math.sqrt(em) / lambdas[0]
    b = math.sqrt(ex) / lambdas[1]
    c = math.sqrt(ef) / lambdas[2]
    d = (1.0 - eta) * omega_settle / lambdas[3]
    return a * a + b**4 + c**4 + d * d


def eta_rate(eta: float, I_h: float, I_s: float, cfg: AutonomyConfig) -> float:
    """η̇, P1 (18)-(19): η_r = (η/ρ + ε)(1 − I_h − I_s), held at the bounds 0 and 1."""
    r = (eta / cfg.rho + cfg.epsilon) * (1.0 - I_h - I_s)
    if eta <= 0.0:
        return max(r, 0.0)
    if eta >= 1.0:
        return min(r, 0.0)
    return r


def step_eta(eta: float, I_h: float, I_s: float, dt: float, cfg: AutonomyConfig) -> float:
    """One explicit Euler step of (18), kept in [0, 1]."""
    return min(max(eta + dt * eta_rate(eta, I_h, I_s, cfg), 0.0), 1.0)


class AutonomyLaw:
    """The student's :class:`~student_station.reference.AutonomySource`: P1 (18)-(21) on the
    operator force f_d,s, the learner's motion error e_m and the tracking errors."""

    def __init__(self, cfg: AutonomyConfig) -> None:
        self.cfg = cfg
        self.eta = float(cfg.eta0)
        self.terms = AutonomyTerms(self.eta, 0.0, 0.0)
        self._I_s = 0.0  # I_s of the last step not ``stalled``
        self._lambdas = _lambdas(cfg)

    def step(self, f_d, ref, x, f_ext, dt, stalled: bool = False) -> float:
        """One step of (18). ``stalled``: the station has just coasted through a stall, so
        its tracking errors are the stall's, not the skill's, and say nothing of confidence.
        I_s is then the larger of its last value from before and 1: η cannot rise (whatever
        the errors, and however long the stalls go on), falls by the pre-stall errors if they
        were large, and I_h, the operator's force measured at the teacher, lowers it as ever
        (an operator stepping in is never ignored, however often the station stalls)."""
        cfg = self.cfg
        I_h = _intention(f_d, cfg.lambda_1)
        if stalled:
            I_s = max(self._I_s, 1.0)
        else:
            I_s = _unconfidence(
                self.eta, ref.e_m, ref.x_ref, x, ref.f_ref, f_ext, ref.omega_settle, self._lambdas
            )
        if not (np.isfinite(I_h) and np.isfinite(I_s)):  # never let a bad input move η
            return self.eta
        if not stalled:
            self._I_s = I_s
        self.eta = step_eta(self.eta, I_h, I_s, dt, cfg)
        self.terms = AutonomyTerms(self.eta, I_h, I_s)
        return self.eta
