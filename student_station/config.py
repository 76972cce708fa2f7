"""The student station's configuration: one dataclass per component, composed."""

from __future__ import annotations

from dataclasses import dataclass, field

from common.liveliness import LinkConfig
from common.messages import MessageLimits
from common.panda import PandaConfig
from common.passivity import TdpaConfig
from common.safety import SafetyConfig
from common.sim import SceneConfig
from common.task_control import Gains, PostureConfig, ShapingConfig
from student_station.autonomy import AutonomyConfig
from student_station.force_control import ForceControlConfig
from student_station.learner import LearnerConfig
from student_station.tank import TankConfig


@dataclass(frozen=True)
class SensingConfig:
    """Contact force estimation from joint torques, with Gaussian sensor noise."""

    force_noise_n: float = 0.4  # std per axis
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.force_noise_n <= 20.0:
            raise ValueError(f"force_noise_n must be in [0, 20] N, got {self.force_noise_n}")


@dataclass(frozen=True)
class StudentConfig:
    # None: η from the autonomy law of P1 (18)-(21); a number pins η there (teleoperation-only
    # runs: η = 0 is plain bilateral teleoperation)
    eta: float | None = None
    autonomy: AutonomyConfig = field(default_factory=AutonomyConfig)
    # Run the online learner as the reference source (else hold the start pose).
    learn: bool = True
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    force: ForceControlConfig = field(default_factory=ForceControlConfig)  # u_f,s of P1 (7)
    tank: TankConfig = field(default_factory=TankConfig)  # passivates u_f,s (P1 ref [28])
    start_xyz: tuple[float, float, float] = (0.45, 0.0, 0.22)  # tool start, 2 cm above the table
    teleop: Gains = field(default_factory=lambda: Gains(2000.0, 100.0))  # K_t,s, D_t,s of P1 (8)
    # (8) tracks the teacher's x-y position and velocity predicted over the link's delay to
    # second order (PeerLink.predicted), at most this long: over a delayed link the SR would
    # otherwise learn the skill a delay late, and its phase slipped further back each time the
    # lead passed to it (Ω read 0.3% low per 50 ms of delay)
    motion_prediction_s: float = 0.1
    # in teleoperation the SR is shaped like the teacher's handle (same apparent mass), so the
    # operator's force f_d of (8) accelerates an identical robot; keep it equal to the teacher's
    shaping: ShapingConfig = field(default_factory=ShapingConfig)
    impedance: Gains = field(default_factory=lambda: Gains(2000.0, 100.0))  # K_s, D_s of P1 (6)
    hold: Gains = field(default_factory=lambda: Gains(4000.0, 180.0))  # safe state: stiff hold
    safety: SafetyConfig = field(default_factory=SafetyConfig)  # the arm's reflexes
    sensing: SensingConfig = field(default_factory=SensingConfig)
    panda: PandaConfig = field(default_factory=PandaConfig)
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(table=True))
    posture: PostureConfig = field(default_factory=PostureConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    tdpa: TdpaConfig = field(default_factory=TdpaConfig)  # passivity of the channel
    limits: MessageLimits = field(default_factory=MessageLimits)
    trace_hz: float = 100.0  # decimated trace of the station's signals
    metrics_settle_s: float = 2.0  # tracking errors count from this long after the teacher appears

    def __post_init__(self) -> None:
        if self.eta is not None and not 0.0 <= self.eta <= 1.0:
            raise ValueError(f"eta must be in [0, 1], got {self.eta}")
        if not 0.0 <= self.motion_prediction_s <= 1.0:
            raise ValueError(
                f"motion_prediction_s must be in [0, 1] s, got {self.motion_prediction_s}"
            )
        if not 1.0 <= self.trace_hz <= 1000.0:
            raise ValueError(f"trace_hz must be in [1, 1000], got {self.trace_hz}")
        if not self.metrics_settle_s >= 0.0:
            raise ValueError(f"metrics_settle_s must be >= 0 s, got {self.metrics_settle_s}")
