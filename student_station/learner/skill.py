"""A learned skill (what a skill file holds) and its player, which reproduces the reference."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from student_station.learner.basis import PeriodicBasis
from student_station.learner.config import DMPConfig
from student_station.learner.dmp import play


@dataclass(frozen=True, eq=False)
class Skill:
    """Everything needed to reproduce a skill: Ω, anchor x_g, weights, the DMP parameters and
    the phase and DMP state it starts from."""

    omega: float  # Ω, rad/s
    anchor: np.ndarray  # (3,) x_g, m
    w_motion: np.ndarray  # (3, N)
    w_force: np.ndarray  # (3, N)
    phase: float  # s at the start of playback
    x0: np.ndarray  # (3,) DMP state at the start
    xd0: np.ndarray  # (3,)
    dmp: DMPConfig

    def __post_init__(self) -> None:
        n = self.dmp.n_basis
        for name, shape in (
            ("anchor", (3,)),
            ("w_motion", (3, n)),
            ("w_force", (3, n)),
            ("x0", (3,)),
            ("xd0", (3,)),
        ):
            value = getattr(self, name)
            if value.shape != shape:
                raise ValueError(f"skill {name} must have shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"skill {name} has non-finite values")
        if not (math.isfinite(self.omega) and self.omega > 0.0):
            raise ValueError(f"skill omega must be > 0 rad/s, got {self.omega}")


class SkillPlayer:
    """Plays a :class:`Skill` back: ṡ = Ω, DMP (9) with the learned γ_m, f_ref = γ_f(s)."""

    def __init__(self, skill: Skill) -> None:
        self.skill = skill
        self.basis = PeriodicBasis(skill.dmp)
        self.W = np.vstack((skill.w_motion, skill.w_force))
        self.s = skill.phase
        self.x = np.array(skill.x0, dtype=float)
        self.xd = np.array(skill.xd0, dtype=float)
        self.xdd = np.zeros(3)
        self._f_ref = np.zeros(skill.w_force.shape[0])
        self._psi = np.zeros(skill.dmp.n_basis)
        self._gamma = np.zeros(self.W.shape[0])

    def step(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        sk, b = self.skill, self.basis
        self.s = (self.s + sk.omega * dt) % (2.0 * math.pi)
        play(
            self.s, sk.omega, dt, b.c, b.h, b.r, self.W, sk.anchor, sk.dmp.alpha_x,
            sk.dmp.beta_x, self.x, self.xd, self.xdd, self._f_ref, self._psi, self._gamma,
        )  # fmt: skip
        return self.x.copy(), self.xd.copy(), self.xdd.copy(), self._f_ref.copy()
