"""The rolling student alone, in process: one phase on one piece of dough, no teacher.

Lands the pin at the reference's start, rolls until the reference is done (or the pin is
stuck and given up), retreats, and returns the phase's trace. ``teleteach roll-eval`` and the
tests use it; the station with a teacher runs the same :class:`RollingArm` tick.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.dough import Dough, DoughConfig
from student_station.rolling.arm import RollingArm, RollingArmConfig
from student_station.rolling.controller import Stage
from student_station.rolling.reference import ReferenceSource

# trace columns
COLUMNS = (
    "t", "stage", "stroke", "phase", "beta",
    "f_kf_x", "f_kf_y", "f_kf_z", "f_raw_x", "f_raw_y", "f_raw_z",
    "x", "y", "z", "x_d", "y_d", "f_d_z", "u_x", "u_y", "u_z",
)  # fmt: skip
COL = {name: i for i, name in enumerate(COLUMNS)}


class SoloRun(NamedTuple):
    trace: np.ndarray  # (n, len(COLUMNS)), one row a tick
    dough: Dough
    thickness0_m: float  # the rolled zone's mean thickness before the phase
    stuck: bool
    t_stuck_s: float | None
    crossings: list[str]


def run_solo(
    cfg: RollingArmConfig,
    dough_cfg: DoughConfig,
    reference: ReferenceSource,
    center: tuple[float, float],
    hover_m: float = 0.03,
    rolled_half_m: float = 0.04,
    max_s: float = 120.0,
) -> SoloRun:
    """One phase: hover ``hover_m`` above the dough at the reference's start, approach, roll,
    retreat. ``max_s`` bounds the phase's simulated time."""
    above = reference.start().copy()  # the pin's axis resting on the dough's top
    above[2] += hover_m
    arm = RollingArm(cfg, center, above)
    dough = arm.place(dough_cfg)
    thickness0 = dough.summary(rolled_half_m).mean_thickness_m
    arm.start(0.0, above)
    ctl, robot = arm.control, arm.robot
    rows = np.zeros((int(max_s / arm.dt) + 1, len(COLUMNS)))
    ref = reference.at(0.0)
    n, t = 0, 0.0
    while ctl.stage != Stage.DONE and n < len(rows):
        if ctl.rolling and ctl.stage != Stage.TRANSITION_IN:
            ref = reference.at(t - ctl.t_roll)
            if ref.done:
                ctl.end_roll(t)
        arm.tick(t, ref.x, ref.xd, ref.xdd, ref.f)
        stroke = ref.stroke if ctl.stage in (Stage.ROLL, Stage.TRANSITION_OUT) else -1
        rows[n, :5] = t, int(ctl.stage), stroke, ref.phase, ctl.beta
        rows[n, 5:8], rows[n, 8:11], rows[n, 11:14] = ctl.kf.f, arm.f_raw, robot.x
        rows[n, 14:17] = ref.x[0], ref.x[1], ref.f[2]
        rows[n, 17:20] = arm.u_task
        n += 1
        t += arm.dt
    return SoloRun(rows[:n], dough, thickness0, ctl.stuck, ctl.t_stuck, arm.crossings)
