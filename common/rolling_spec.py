"""What a rolling scenario file holds (P2 §IV, dough rolling), as frozen values.

:mod:`common.rolling_scenario` reads and validates the file into these.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

from common.dough import DoughConfig, RollerConfig
from common.scenario import DEFAULT_DAMPING_N_S_M, DEFAULT_STIFFNESS_N_M, FourierAxis


class Control(enum.Enum):
    """Who drives the student arm in a phase."""

    TELEOPERATION = "teleoperation"  # the hand drives x-y-z through the teacher arm, P2 (4)-(5)
    FORCE_TELEOPERATION = "force_teleoperation"  # x-y by the learned stroke, f_z by the hand
    AUTONOMOUS = "autonomous"  # the skill alone, hands off
    SHARED = "shared"  # the skill, corrected by the hand through the teacher arm (P2 Fig. 9)


@dataclass(frozen=True)
class RollingOperatorSpec:
    """The operator's hand on the teacher robot's handle."""

    stiffness: float = DEFAULT_STIFFNESS_N_M  # N/m
    damping: float = DEFAULT_DAMPING_N_S_M  # N s/m
    reaction_s: float = 0.2  # perception to action, in shared control
    perception_hz: float = 5.0  # low-pass of what the hand feels


@dataclass(frozen=True)
class Criteria:
    """P2's verdicts: stuck when |f_y| > ``stuck_fy`` (N) for ``stuck_s`` (Fig. 8); a success
    below ``success_fy`` (N, Fig. 10); finished when thinner by ``finished_thinning``."""

    stuck_fy: float = 6.0
    stuck_s: float = 0.1
    success_fy: float = 2.0
    finished_thinning: float = 0.15  # share of the rolled zone's mean thickness


@dataclass(frozen=True)
class StrokeSpec:
    """The hand's rolling motion in the demonstration: minimum-jerk strokes along y."""

    amplitude: float  # m, along y around the centre
    duration: float  # s per stroke
    strokes: int  # per phase, unless the phase says otherwise
    approach_speed: float  # m/s, lowering onto the dough
    hover: float  # m above the dough's top


@dataclass(frozen=True)
class CorrectSpec:
    """The scripted operator's correction in shared control (docs/rolling.md)."""

    fy_target: float  # N, the felt |f_y| the hand drives towards
    start_fy: float  # N, the felt |f_y| at which the hand starts correcting
    gain: float  # m/(N s): hand rate per newton of felt excess
    max_rate: float  # m/s
    lift: tuple[float, float]  # m, the hand's range around its grasp height, lo < 0 < hi
    device_gain: float  # N/m: handle displacement to the device output u_z
    # the share of that rate at which the hand presses again while it feels less than its
    # target: a person lifts at once when the pin drags and leans in again slowly
    relax: float = 1.0


@dataclass(frozen=True)
class ExpectSpec:
    """What a phase's run must show; None = not checked."""

    success: bool | None = None
    stuck: bool | None = None
    finished: bool | None = None
    fy_max_gt: float | None = None  # N
    fy_max_lt: float | None = None  # N
    effort_ratio_lt: float | None = None  # last stroke's operator effort over the second's
    motion_rmse_y_lt: float | None = None  # m, against the demonstrated stroke
    after_stroke: int | None = None  # the f_y bounds hold after this many strokes
    fz_mean: tuple[float, float] | None = None  # N, [lo, hi]


@dataclass(frozen=True)
class PhaseSpec:
    """One phase on a fresh piece of ``dough``; the station times its stages."""

    name: str
    dough: str  # a key of RollingScenario.doughs
    control: Control
    fz: FourierAxis | None  # N, the hand's force over the stroke's phase (teleoperation only)
    learn: str | None  # "motion", "force" or None
    save: str | None  # the name the produced skill is saved under
    skill: str | None  # a skill saved by an earlier phase, or a skill file as written
    skill_file: Path | None  # the file when ``skill`` is not a saved name, else None
    strokes: int
    correct: CorrectSpec | None  # shared control only
    expect: ExpectSpec = field(default_factory=ExpectSpec)


@dataclass(frozen=True)
class RollingScenario:
    """Phases rolling doughs around a centre on the table."""

    name: str
    center: tuple[float, float]  # m, base frame, on the table
    operator: RollingOperatorSpec
    roller: RollerConfig
    criteria: Criteria
    doughs: dict[str, DoughConfig]
    stroke: StrokeSpec
    phases: tuple[PhaseSpec, ...]
    path: str  # where it was loaded from
    crc: int  # zlib.crc32 of the file's bytes (u32): both stations check they read the same

    def phase_index(self, name: str) -> int:
        """Index of the phase called ``name`` (KeyError naming the phases if none)."""
        for i, phase in enumerate(self.phases):
            if phase.name == name:
                return i
        names = ", ".join(p.name for p in self.phases)
        raise KeyError(f"{self.path}: no phase {name!r} (phases: {names})")

    def skills_saved_before(self, i: int) -> tuple[str, ...]:
        """Skill names saved by phases 0 … i−1, in order (0 <= i <= len(phases))."""
        if not 0 <= i <= len(self.phases):
            raise IndexError(f"phase index must be in [0, {len(self.phases)}], got {i}")
        return tuple(p.save for p in self.phases[:i] if p.save is not None)
