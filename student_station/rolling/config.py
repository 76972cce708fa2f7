"""The rolling student station's configuration."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from common.liveliness import LinkConfig
from common.messages import MessageLimits
from common.rolling_spec import RollingScenario
from student_station.rolling.arm import RollingArmConfig


@dataclass(frozen=True)
class RollingStudentConfig:
    arm: RollingArmConfig = field(default_factory=RollingArmConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    limits: MessageLimits = field(default_factory=MessageLimits)
    trace_hz: float = 100.0
    skills_dir: str | None = None  # where learned skills are saved (None: kept in memory)
    # learn at a phase's end on a thread (real time: the loop keeps its rate) or in the tick
    # (lockstep: deterministic)
    learn_in_background: bool = False

    def __post_init__(self) -> None:
        if not 1.0 <= self.trace_hz <= 1000.0:
            raise ValueError(f"trace_hz must be in [1, 1000], got {self.trace_hz}")

    def arm_for(self, scn: RollingScenario) -> RollingArmConfig:
        """The arm with the scenario's pin and its stuck criterion."""
        control = replace(
            self.arm.control,
            stuck_fy_n=scn.criteria.stuck_fy,
            stuck_s=scn.criteria.stuck_s,
            approach_speed_m_s=scn.stroke.approach_speed,
        )
        return replace(self.arm, control=control, roller=scn.roller)

    def hover_above(self, scn: RollingScenario, p: int) -> np.ndarray:
        """Where the pin's axis hovers before phase ``p``: over the first stroke's start,
        ``[stroke].hover`` above the phase's dough."""
        dough = scn.doughs[scn.phases[min(p, len(scn.phases) - 1)].dough]
        z = self.arm.scene.table_height_m + dough.thickness_m + scn.roller.radius_m
        return np.array([scn.center[0], scn.center[1] - scn.stroke.amplitude, z + scn.stroke.hover])
