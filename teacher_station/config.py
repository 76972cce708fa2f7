"""The teacher station's configuration: one dataclass per component, composed."""

from __future__ import annotations

from dataclasses import dataclass, field

from common.liveliness import LinkConfig
from common.messages import MessageLimits
from common.panda import PandaConfig
from common.passivity import TdpaConfig
from common.safety import ReleaseConfig, SafetyConfig
from common.sim import SceneConfig
from common.task_control import Gains, PostureConfig, ShapingConfig
from teacher_station.operator import OperatorConfig


@dataclass(frozen=True)
class TeacherConfig:
    start_z_m: float = 0.22  # handle height at start; x-y start at the scenario's centre
    pd_plus: Gains = field(default_factory=lambda: Gains(1500.0, 80.0))  # K_t, D_t of P1 (2)
    render_gain: float = 1.0  # scale of the rendered remote contact force
    # The PD+ pull goes to the SR's position predicted over the link's delay with its velocity
    # (at most this long): over a delayed link the handle would otherwise trail the autonomous
    # SR by the delay, and the hand following the same skill would push against it, which the
    # student reads as an intention to teach (P1 (20)).
    pull_prediction_s: float = 0.1
    shaping: ShapingConfig = field(default_factory=ShapingConfig)  # the handle's apparent mass
    hold: Gains = field(default_factory=lambda: Gains(300.0, 40.0))  # handle safe state
    # the safe state along the table's normal once the student has been there (while the
    # link is lost, and as it ramps back in): as stiff as the coupling it stands in for, so
    # that the operator's press (up to 20 N) sinks the handle little more than 1 cm while no
    # contact is rendered, and a student back from a stall finds the handle where its tool
    # is, not pressed centimetres into the table; across the table it follows the hand
    hold_normal: Gains = field(default_factory=lambda: Gains(1500.0, 80.0))
    # the handle's floor along the normal, this far below the SR's tool (m): just past the
    # deepest the handle goes below the tool in a demonstration on a LAN (9 mm in the paper's
    # run, the contact's compliance under the press), so that it acts only where the rendered
    # contact falls short of the hand's press; see teacher_station.controller.command
    floor_m: float = 0.01
    safety: SafetyConfig = field(default_factory=SafetyConfig)  # the arm's reflexes
    release: ReleaseConfig = field(default_factory=ReleaseConfig)  # a released handle is braked
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    panda: PandaConfig = field(default_factory=PandaConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)  # free space, no table
    posture: PostureConfig = field(default_factory=PostureConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    tdpa: TdpaConfig = field(default_factory=TdpaConfig)  # passivity of the channel
    limits: MessageLimits = field(default_factory=MessageLimits)
    trace_hz: float = 100.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.render_gain <= 2.0:
            raise ValueError(f"render_gain must be in [0, 2], got {self.render_gain}")
        if not 0.0 <= self.pull_prediction_s <= 1.0:
            raise ValueError(f"pull_prediction_s must be in [0, 1] s, got {self.pull_prediction_s}")
        if not 0.0 < self.start_z_m < 1.0:
            raise ValueError(f"start_z_m must be in (0, 1) m, got {self.start_z_m}")
        if not 0.0 < self.floor_m <= 0.5:
            raise ValueError(f"floor_m must be in (0, 0.5] m, got {self.floor_m}")
        if not 1.0 <= self.trace_hz <= 1000.0:
            raise ValueError(f"trace_hz must be in [1, 1000], got {self.trace_hz}")
