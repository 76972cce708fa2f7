"""One phase of a rolling scenario on the student: its reference, its record, its end.

The reference by the phase's control (P2 §IV): TELEOPERATION, x-y follow the teacher's handle
(P2 (4), relative to where both were when the roll began) and f_z is the operator's force on
the handle; FORCE_TELEOPERATION, x-y from the learned stroke and f_z the operator's; AUTONOMOUS,
the skill; SHARED, the skill with the operator's correction. At the end: the figures
(:mod:`common.rolling_metrics`), the demonstrations learned, the skills saved.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from common.dough import Dough
from common.rolling_metrics import ROLL, phase_figures, rmse_after_shift, verdict
from common.rolling_spec import Control, PhaseSpec
from student_station.dmp import DMPConfig
from student_station.rolling.reference import RollRef
from student_station.rolling.skill import SkillReference, learn_force, learn_motion
from student_station.rolling.skill_file import load_compliant, save_compliant

ROLLED_HALF_M = 0.04
REVERSAL_M_S = 0.01  # the hand's stroke speed beyond which its direction counts
COLS = ("t", "stage", "stroke", "fx", "fy", "fz", "ux", "uy", "uz", "x", "y", "gamma", "u_dev")


class TeleopReference:
    """x-y of the teacher's handle relative to its position when the roll began, from the
    pin's own start; f_z the operator's force on the handle (P2 (4), the force by hand)."""

    def __init__(self, start: np.ndarray) -> None:
        self._start = start.copy()
        self._grasp: np.ndarray | None = None
        self._x, self._xd, self._z3, self._f = start.copy(), np.zeros(3), np.zeros(3), np.zeros(3)
        self.stroke, self._sign = 0, 0.0  # strokes counted at the hand's reversals

    def start(self) -> np.ndarray:
        return self._start

    def at(self, t: float, teacher) -> RollRef:
        if teacher is not None:
            if self._grasp is None:
                self._grasp = np.array(teacher.x, dtype=float)
            self._x[:2] = self._start[:2] + (teacher.x[:2] - self._grasp[:2])
            self._xd[:2] = teacher.xd[:2]
            self._f[2] = min(float(teacher.f_h[2]), 0.0)  # the hand presses; it never pulls
            v = float(teacher.xd[1])
            if abs(v) > REVERSAL_M_S:
                if self._sign != 0.0 and (v > 0.0) != (self._sign > 0.0):
                    self.stroke += 1
                self._sign = v
        return RollRef(self._x, self._xd, self._z3, self._f, self.stroke, 0.0, False)


class PhaseRun:
    """The reference and the per-tick record of one phase."""

    def __init__(self, spec: PhaseSpec, index: int, source, z: float, thickness0: float):
        self.spec, self.index, self.source, self.z = spec, index, source, z
        self.thickness0 = thickness0
        self.ends_with_teacher = spec.control == Control.TELEOPERATION
        self.finished = False
        self.gamma = 0
        start = source.start()
        f0 = source.at(0.0).f.copy() if isinstance(source, SkillReference) else np.zeros(3)
        self.ref_at_start = RollRef(start.copy(), np.zeros(3), np.zeros(3), f0, 0, 0.0, False)
        self.last = self.ref_at_start
        self.rows = np.zeros((200_000, len(COLS)))
        self.n = 0
        self._view = np.zeros(3)
        self._view_k = 0

    def landing(self, teacher) -> RollRef:
        """The reference while the pin lands (TRANSITION_IN): the stroke's start, pressing
        with the skill's first force or, under the operator's hand, with the hand's."""
        ref = self.ref_at_start
        if self.spec.control in (Control.TELEOPERATION, Control.FORCE_TELEOPERATION):
            ref.f[2] = min(float(teacher.f_h[2]), 0.0) if teacher is not None else 0.0
        return ref

    def reference(self, t_roll: float, teacher) -> RollRef:
        if isinstance(self.source, TeleopReference):
            ref = self.source.at(t_roll, teacher)
        else:
            ref = self.source.at(t_roll)
            if self.spec.control == Control.FORCE_TELEOPERATION and teacher is not None:
                ref.f[2] = min(float(teacher.f_h[2]), 0.0)
        self.last = ref
        return ref

    def record(self, station, ref: RollRef, gamma: int) -> None:
        arm = station.arm
        ctl = arm.control
        self.gamma = gamma
        if self.n < len(self.rows):
            stroke = ref.stroke if ctl.stage == ROLL else -1
            self.rows[self.n] = (
                station.sim_time(), int(ctl.stage), stroke, *ctl.kf.f, *arm.u_task,
                arm.robot.x[0], arm.robot.x[1], gamma, station.u_dev[2],
            )  # fmt: skip
            self.n += 1

    def column(self, name: str) -> np.ndarray:
        return self.rows[: self.n, COLS.index(name)]

    def dough_view(self, arm) -> np.ndarray:
        """What the operator sees of the dough (P2's camera): the pin's sinkage, the rolled
        zone's mean thickness, its thinning; refreshed ten times a second."""
        if arm.dough is not None and (self._view_k % 100 == 0):
            x = arm.robot.x
            r = arm.cfg.roller.radius_m
            top = arm.dough.top(x[0], x[1])
            thick = arm.dough.summary(ROLLED_HALF_M).mean_thickness_m
            self._view[:] = max(top - (x[2] - r), 0.0), thick, 1.0 - thick / self.thickness0
        self._view_k += 1
        return self._view

    def h_now(self) -> float:
        if isinstance(self.source, SkillReference):
            pl = self.source.player
            return float(pl.coupling.delta(pl.x_phase)) if pl.applies_h else 0.0
        return 0.0


def _skill(station, spec: PhaseSpec):
    if spec.skill_file is not None:
        return load_compliant(spec.skill_file)[0]
    return station.skills[spec.skill]


def reference_for(station, spec: PhaseSpec, index: int) -> PhaseRun:
    """The phase's reference source, by its control."""
    scn = station.scenario
    dough = scn.doughs[spec.dough]
    z = station.arm.table_z + dough.thickness_m + scn.roller.radius_m
    start = np.array([scn.center[0], scn.center[1] - scn.stroke.amplitude, z])
    if spec.control == Control.TELEOPERATION:
        source = TeleopReference(start)
    elif spec.control == Control.FORCE_TELEOPERATION:
        source = SkillReference(station.skills["_motion"], z, spec.strokes)
    else:
        source = SkillReference(_skill(station, spec), z, spec.strokes)
    zone = Dough(dough, scn.roller, scn.center, station.arm.table_z).summary(ROLLED_HALF_M)
    return PhaseRun(spec, index, source, z, zone.mean_thickness_m)


def _on_tick_grid(t: np.ndarray, values: np.ndarray, dt: float) -> tuple:
    """``values`` (T, D) sampled at ``t`` (s) on the ticks from t[0], every ``dt``: the
    samples themselves, or, where the real-time loop skipped ticks under load (coasting
    through them), interpolated over the gap (the stroke's fit needs uniform samples)."""
    if len(t) < 3 or np.all(np.abs(np.diff(t) - dt) <= 1e-3 * dt):
        return t, values
    grid = t[0] + dt * np.arange(int(round((t[-1] - t[0]) / dt)) + 1)
    return grid, np.column_stack([np.interp(grid, t, v) for v in values.T])


def _learn(station, run: PhaseRun) -> None:
    """The demonstrations of a phase: the stroke (motion) or the force."""
    spec, roll = run.spec, run.column("stage") == ROLL
    t = run.column("t")[roll]
    if spec.learn == "motion":
        xy = np.column_stack([run.column("x")[roll], run.column("y")[roll]])
        f_hold = float(np.mean(run.column("fz")[roll]))
        t_grid, xy = _on_tick_grid(t, xy, station.dt)
        station.skills["_motion"] = learn_motion(t_grid, xy, spec.strokes, f_hold, DMPConfig())
        station.demo_y = run.column("y")[roll].copy()
    elif spec.learn == "force":
        stroke = run.column("stroke")[roll].astype(int)
        skill = learn_force(station.skills["_motion"], t, run.column("fz")[roll], stroke)
        station.skills[spec.save or "_force"] = skill


def _save(station, run: PhaseRun) -> None:
    spec = run.spec
    if spec.save is None:
        return
    skill = station.skills.get(spec.save)
    if spec.control == Control.SHARED:
        skill = run.source.player.corrected()
    station.skills[spec.save] = skill
    folder = station.cfg.skills_dir
    if folder is not None and skill is not None:
        t = station.sim_time()
        path = Path(folder) / f"{spec.save}-t{t:05.1f}s.msgpack"
        save_compliant(path, skill, {"phase": spec.name, "t_s": t})
        station.saved[spec.save] = str(path)


def correction_figures(run: PhaseRun) -> dict:
    """Shared control: the operator's effort per stroke (mean |u| while rolling it), how much
    of the roll γ was on, and the last stroke's effort over the second's."""
    roll = run.column("stage") == ROLL
    stroke, u = run.column("stroke")[roll], np.abs(run.column("u_dev")[roll])
    ks = [k for k in range(int(stroke.max()) + 1) if (stroke == k).any()] if roll.any() else []
    effort = [float(u[stroke == k].mean()) for k in ks]
    ratio = effort[-1] / effort[1] if len(effort) > 2 and effort[1] > 0 else math.nan
    return {
        "gamma_fraction": float(run.column("gamma")[roll].mean()),
        "effort_n_per_stroke": effort,
        "effort_ratio_last_over_second": ratio,
    }


def finish_phase(station, run: PhaseRun) -> dict:
    """The phase's figures and verdict; its demonstrations learned, its skill saved (the
    caller marks the run finished once this has returned)."""
    arm, spec, scn = station.arm, run.spec, station.scenario
    _learn(station, run)
    _save(station, run)
    end = arm.dough.summary(ROLLED_HALF_M)
    f = np.column_stack([run.column(c) for c in ("fx", "fy", "fz")])
    u = np.column_stack([run.column(c) for c in ("ux", "uy", "uz")])
    fig = phase_figures(
        run.column("t"), run.column("stage"), run.column("stroke"), f, u,
        run.thickness0, end.mean_thickness_m, scn.criteria,
    )  # fmt: skip
    fig["volume_error"] = end.volume_error
    roll = run.column("stage") == ROLL
    per_stroke = []
    if roll.any():
        st, fy = run.column("stroke")[roll], np.abs(run.column("fy")[roll])
        per_stroke = [float(fy[st == k].max()) for k in range(int(st.max()) + 1) if (st == k).any()]
    if spec.control == Control.SHARED:
        fig["correction"] = correction_figures(run)
        fig["effort_ratio"] = fig["correction"]["effort_ratio_last_over_second"]
    demo_y = getattr(station, "demo_y", None)
    if demo_y is not None and roll.any() and spec.control != Control.TELEOPERATION:
        fig["motion_rmse_y_m"] = rmse_after_shift(run.column("y")[roll], demo_y, 500)
    return {
        "name": spec.name,
        "dough": {"name": spec.dough, "yield_pa": scn.doughs[spec.dough].yield_pa},
        "control": spec.control.value,
        "skill": spec.skill,
        **fig,
        "fy_max_per_stroke_n": per_stroke,
        "expect": verdict(fig, spec.expect, np.array(per_stroke)),
    }
