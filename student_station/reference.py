"""Where the student's autonomous reference and its autonomy level come from (the seams).

The online learner (:mod:`student_station.learning`, P1 (9)-(17), (22)-(27)) and the autonomy law
(:mod:`student_station.autonomy`, P1 (18)-(21)) plug in here; :class:`HoldReference` and
:class:`FixedAutonomy` stand in for them in teleoperation-only runs and tests.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


class Reference(NamedTuple):
    """The autonomous reference at one tick (base frame, SI)."""

    x_ref: np.ndarray  # (3,) m
    xd_ref: np.ndarray  # (3,) m/s
    xdd_ref: np.ndarray  # (3,) m/s²
    f_ref: np.ndarray  # (3,) N, force to apply on the environment
    omega: float  # rad/s, base frequency Ω of the skill (0 if none)
    e_m: np.ndarray = _ZERO3  # (3,) m, the oscillators' motion error, for P1 (21)
    omega_settle: float = 0.0  # relative distance of Ω from its last period's mean


class ReferenceSource(Protocol):
    def step(
        self, x: np.ndarray, xd: np.ndarray, f_ext: np.ndarray, eta: float, dt: float
    ) -> Reference: ...


class AutonomySource(Protocol):
    terms: tuple  # (η, I_h, I_s) of the last step, for the trace

    def step(
        self,
        f_d: np.ndarray,
        ref: Reference,
        x: np.ndarray,
        f_ext: np.ndarray,
        dt: float,
        stalled: bool = False,
    ) -> float: ...


class HoldReference:
    """A reference that holds the pose it first sees (or ``x_hold``), with no force."""

    def __init__(self, x_hold: np.ndarray | None = None) -> None:
        self._x = None if x_hold is None else np.array(x_hold, dtype=float)
        self._zero = np.zeros(3)

    def step(self, x, xd, f_ext, eta, dt) -> Reference:
        if self._x is None:
            self._x = np.array(x, dtype=float)
        return Reference(self._x, self._zero, self._zero, self._zero, 0.0)


class FixedAutonomy:
    """η held at a configured value."""

    def __init__(self, eta: float) -> None:
        if not 0.0 <= eta <= 1.0:
            raise ValueError(f"eta must be in [0, 1], got {eta}")
        self.eta = float(eta)
        self.terms = (self.eta, 0.0, 0.0)  # (η, I_h, I_s) as the autonomy law reports them

    def step(self, f_d, ref, x, f_ext, dt, stalled=False) -> float:
        return self.eta
