"""The online tactile-skill learner (P1 §3.2, §3.4, §6.1): adaptive frequency oscillators, a
periodic DMP and RLS for motion, RLS for force. Pure numpy, no I/O."""

from student_station.learner.config import LearnerConfig
from student_station.learner.learner import LearnerOutput, SkillLearner
from student_station.learner.skill import Skill, SkillPlayer

__all__ = ["LearnerConfig", "LearnerOutput", "Skill", "SkillLearner", "SkillPlayer"]
