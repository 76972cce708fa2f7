"""The online learner as the student's reference source (the seam of ``reference.py``)."""

from __future__ import annotations

import numpy as np

from student_station.learner import LearnerConfig, Skill, SkillLearner
from student_station.reference import Reference


class LearnerReference:
    """Learns from the student's own motion and contact force while η < 1 and plays the learned
    skill as the autonomous reference (P1 §3.2)."""

    def __init__(self, cfg: LearnerConfig, dt: float, skill: Skill | None = None) -> None:
        self.learner = SkillLearner(cfg, dt)
        if skill is not None:
            self.learner.load(skill)

    def step(
        self, x: np.ndarray, xd: np.ndarray, f_ext: np.ndarray, eta: float, dt: float
    ) -> Reference:
        lr = self.learner
        lr.advance(x, f_ext, eta, dt)
        return Reference(
            lr.x_ref.copy(),
            lr.xd_ref.copy(),
            lr.xdd_ref.copy(),
            lr.f_ref.copy(),
            lr.Omega,
            lr.afo.err[:3].copy(),
            abs(lr.Omega - lr.Omega_before) / lr.Omega,
        )
