"""The scripted operator of P2's dough rolling on a point-mass handle, against synthetic
students rendered through P2 (5): each phase kind, its perception and its configuration."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from common.rolling_scenario import load_rolling_scenario
from common.rolling_spec import RollingScenario
from common.scenario import FourierAxis
from common.strokes import stroke_at
from student_station.correction.shared import SharedControl
from teacher_station.rolling.haptic import HapticConfig, render_feedback
from teacher_station.rolling.operator import RollingOperator, RollingOperatorConfig, TeleopStage

DOUGH = Path(__file__).resolve().parent.parent / "scenarios" / "dough.toml"
DT = 0.001
MASS_KG = 2.0  # the TR's apparent mass at its handle
HAPTIC = HapticConfig()
HOVER, APPROACH, TRANSITION_IN, ROLL, TRANSITION_OUT, RETREAT = range(6)  # the student's stages


@lru_cache(maxsize=1)
def scenario() -> RollingScenario:
    return load_rolling_scenario(DOUGH)


def operator(name: str, **changes) -> RollingOperator:
    scn = scenario()
    phase = replace(scn.phases[scn.phase_index(name)], **changes)
    return RollingOperator(scn.operator, scn.stroke, phase, scn.center)


class Handle:
    """A point mass at the TR's handle (gravity compensated), semi-implicit Euler."""

    def __init__(self, x0) -> None:
        self.x, self.v = np.array(x0, dtype=float), np.zeros(3)

    def step(self, f: np.ndarray) -> None:
        self.v += f / MASS_KG * DT
        self.x += self.v * DT


class Student:
    """A synthetic student's timeline: hover, approach, transition in, ``strokes`` strokes of
    the scenario's stroke, transition out, retreat; (stage, stroke, phase, ẏ of the pin)."""

    def __init__(self, strokes: int, t_in: float = 1.0, transition_s: float = 0.25) -> None:
        s = scenario().stroke
        self.amplitude, self.duration, self.strokes = s.amplitude, s.duration, strokes
        self.t_in, self.t_roll = t_in, t_in + transition_s
        self.t_out = self.t_roll + strokes * s.duration
        self.t_ret = self.t_out + transition_s

    def at(self, t: float) -> tuple[int, int, float, float]:
        if t < self.t_in:
            return (HOVER if t < 0.5 * self.t_in else APPROACH), 0, 0.0, 0.0
        if t < self.t_roll:
            return TRANSITION_IN, 0, 0.0, 0.0
        p = stroke_at(t - self.t_roll, 0.0, self.amplitude, self.duration, self.strokes)
        if p.index < self.strokes:
            return ROLL, p.index, p.phase, p.yd
        return (TRANSITION_OUT if t < self.t_ret else RETREAT), self.strokes, 0.0, 0.0


# -- configuration -------------------------------------------------------------------------


BAD_OPERATOR = [("reach_s", -1.0), ("contact_n", 0.0), ("search_m", 0.0), ("press_s", 6.0)]
BAD_OPERATOR += [("release_s", math.nan), ("reach_m", 0.0), ("reach_stiffness", -1.0)]
BAD_OPERATOR += [("perception_sample_s", 0.1), ("contact_stages", ()), ("roll_stage", 5)]


@pytest.mark.parametrize(("field", "value"), [*BAD_OPERATOR, ("contact_stages", (2, -1))])
def test_operator_config_rejects(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be"):
        RollingOperatorConfig(**{field: value})


def test_operator_needs_fz_for_the_hand_and_correct_for_shared():
    with pytest.raises(ValueError, match="'demo-force': fz must be given"):
        operator("demo-force", fz=None)
    with pytest.raises(ValueError, match="'correct-soft': correct must be given"):
        operator("correct-soft", correct=None)
    with pytest.raises(RuntimeError, match=r"start\(\)"):
        operator("demo-motion").step(0.0, DT, np.zeros(3), np.zeros(3), np.zeros(3), (0, 0, 0.0))


# -- perception ----------------------------------------------------------------------------


def test_perception_is_low_passed_and_delayed_by_the_reaction_time():
    """A felt step of 5 N at 1 s is perceived at 63% one low-pass time constant after the
    reaction time, and not at all before the reaction time."""
    op, spec = operator("correct-soft"), scenario().operator
    op.start(0.0, np.zeros(3))
    t_63, seen_early = None, 0.0
    for i in range(2000):
        t = i * DT
        felt = np.array([0.0, 5.0 if t >= 1.0 else 0.0, 0.0])
        op.step(t, DT, np.zeros(3), np.zeros(3), felt, (HOVER, 0, 0.0))
        f = op.perceived[1]
        if t < 1.0 + spec.reaction_s - 0.5 * DT:
            seen_early = max(seen_early, f)
        if t_63 is None and f >= 5.0 * (1.0 - math.exp(-1.0)):
            t_63 = t
    assert seen_early == 0.0
    tau = 1.0 / (2.0 * math.pi * spec.perception_hz)
    assert abs(t_63 - (1.0 + spec.reaction_s + tau)) <= 2.0 * DT


# -- teleoperation: the hand draws the strokes and presses ---------------------------------

Z_TOP = 0.0  # m, the dough's top under the follower
K_DOUGH = 2000.0  # N/m
RESIST_N = 1.5  # N, the dough's resistance to rolling


def dough_contact(x: np.ndarray, v: np.ndarray, f_e: np.ndarray) -> None:
    """The follower (ideally at the handle) on a sprung dough that resists rolling along y:
    f_e,z = −k·max(0, z_top − z), f_e,y = R·tanh(ẏ / 1 cm/s) in contact (the tool's force on
    the dough)."""
    sink = max(0.0, Z_TOP - x[2])
    f_e[0] = 0.0
    f_e[1] = RESIST_N * math.tanh(v[1] / 0.01) if sink > 0.0 else 0.0
    f_e[2] = -K_DOUGH * sink


@lru_cache(maxsize=1)
def teleoperation() -> dict:
    op = operator("demo-motion")
    handle = Handle([0.48, -0.03, 0.03])  # off the first stroke's start, above the dough
    op.start(0.0, handle.x)
    f_e, f_m, rows = np.zeros(3), np.zeros(3), []
    for i in range(int(13.0 / DT)):
        t = i * DT
        f_h, gamma, u = op.step(t, DT, handle.x, handle.v, f_m, (HOVER, 0, 0.0))
        dough_contact(handle.x, handle.v, f_e)
        render_feedback(f_e, handle.v, HAPTIC, f_m)
        rows.append((t, op.teleop_stage, *handle.x, *handle.v, *f_e[1:], f_m[1], gamma, *u))
        handle.step(f_h + f_m)
    return {"op": op, "log": np.array(rows), "handle": handle}


def test_teleoperation_draws_the_strokes_along_y():
    run, scn = teleoperation(), scenario()
    log, op, s = run["log"], run["op"], scn.stroke
    on = log[:, 1] == TeleopStage.STROKE
    t0 = log[on, 0][0]
    y_stroke = [stroke_at(t - t0, scn.center[1], s.amplitude, s.duration, 3).y for t in log[on, 0]]
    err_y = np.abs(log[on, 3] - y_stroke)
    # measured 4.14 mm (the dough's 1.5 N and D_m's 10 N s/m against the hand's 600 N/m)
    assert err_y.max() <= 0.006
    assert np.abs(log[on, 2] - scn.center[0]).max() <= 1e-6  # x held at the centre
    assert log[on, 0][-1] - t0 == pytest.approx(3 * s.duration, abs=2 * DT)
    moving = np.abs(log[on, 6]) > 0.02  # the hand feels the dough resist the motion
    assert np.all(np.sign(log[on, 10][moving]) == -np.sign(log[on, 6][moving]))
    assert not log[:, 11:].any()  # no button, no device output
    assert op.teleop_stage == TeleopStage.DONE


def test_teleoperation_lowers_presses_with_fz_and_lifts_by_hover():
    log, handle = teleoperation()["log"], teleoperation()["handle"]
    s = scenario().stroke
    lowering = (log[:, 1] == TeleopStage.LOWER) & (log[:, 4] > Z_TOP + 0.005)
    assert np.mean(log[lowering, 7]) == pytest.approx(-s.approach_speed, rel=0.1)  # −0.0187
    f_z = log[log[:, 1] == TeleopStage.STROKE, 9]
    # measured: mean −5.0013 N, within [−5.178, −4.954] N (the press against the dough's spring)
    assert abs(f_z.mean() + 5.0) <= 0.0025
    assert np.abs(f_z + 5.0).max() <= 0.27
    z_contact = log[log[:, 1] == TeleopStage.PRESS, 4][0]
    assert handle.x[2] == pytest.approx(z_contact + s.hover, abs=1e-4)
    assert np.linalg.norm(handle.v) <= 1e-6


# -- force teleoperation: the hand presses over the student's stroke phase -----------------

TAU_F_S = 0.03  # s, the student's force loop (first order) following the hand's z force
FZ_WAVE = FourierAxis(-5.0, (), (-0.5,))  # N over the stroke's phase


@lru_cache(maxsize=2)
def force_teleoperation(wave: bool) -> dict:
    op = operator("demo-force", fz=FZ_WAVE if wave else FourierAxis(-5.0))
    student, handle = Student(3), Handle([0.5, -0.06, 0.05])
    op.start(0.0, handle.x)
    f_e, f_m, rows = np.zeros(3), np.zeros(3), []
    for i in range(int((student.t_ret + 1.5) / DT)):
        t = i * DT
        stage, stroke, phase, yd = student.at(t)
        f_h, _, _ = op.step(t, DT, handle.x, handle.v, f_m, (stage, stroke, phase))
        target = f_h[2] if stage in (TRANSITION_IN, ROLL, TRANSITION_OUT) else 0.0
        f_e[1] = math.tanh(yd / 0.01)  # 1 N of resistance
        f_e[2] += (target - f_e[2]) * DT / TAU_F_S
        render_feedback(f_e, handle.v, HAPTIC, f_m)
        rows.append((t, stage, stroke, phase, f_h[2], f_e[2], *handle.x, np.abs(f_h).max()))
        handle.step(f_h + f_m)
    return {"log": np.array(rows), "student": student, "handle": handle, "op": op}


def test_force_teleoperation_presses_with_fz_of_the_students_phase():
    run = force_teleoperation(True)
    log, student = run["log"], run["student"]
    fz = np.array([FZ_WAVE.value(2.0 * math.pi * ph) for ph in log[:, 3]])
    after_first = (log[:, 1] == ROLL) & (log[:, 2] >= 1)
    err = np.abs(log[after_first, 4] - fz[after_first])
    # measured 0.116 N: the hand's damping on the handle, which only D_m holds in z (the student
    # presses with the hand's force) against the 0.5 N wave; the wave's ends are 1 N apart
    assert err.max() <= 0.18
    assert np.abs(log[after_first, 5] - fz[after_first]).max() <= 0.2  # its press: 0.145 N
    before = log[:, 0] < student.t_in
    assert np.abs(log[before, 9]).max() <= 1e-12  # the hand only holds the resting handle
    assert np.abs(log[:, 8] - 0.05).max() <= 0.03  # the handle's height drifts (measured 2.1 cm)


def test_force_teleoperation_hand_force_equals_fz_in_steady_state():
    run = force_teleoperation(False)
    log, student, handle = run["log"], run["student"], run["handle"]
    late = (log[:, 1] == ROLL) & (log[:, 0] > student.t_out - 1.0)
    # measured 8.5e-9 N: the handle's slow mode (−3 /s: only D_m holds it in z) has died out
    assert np.abs(log[late, 4] + 5.0).max() <= 1e-7
    assert np.abs(log[late, 5] + 5.0).max() <= 1e-7
    assert np.linalg.norm(handle.v) <= 1e-7  # after the retreat the hand holds it at rest
    assert np.abs(log[-1, 4]) <= 1e-5


# -- autonomous: hands off ------------------------------------------------------------------

HOLD_N_M, HOLD_N_S_M = 300.0, 40.0  # the TR's soft hold of a released handle


def test_autonomous_lets_go_and_the_handle_comes_to_rest():
    op = operator("reproduce-medium")
    handle = Handle([0.5, 0.06, 0.05])
    handle.v[:] = 0.05, -0.03, 0.02  # still moving when the phase begins
    x_hold = handle.x.copy()
    op.start(0.0, handle.x)
    f_max_held, f_max_after = 0.0, 0.0
    for i in range(int(3.0 / DT)):
        t = i * DT
        f_h, gamma, u = op.step(t, DT, handle.x, handle.v, np.zeros(3), (ROLL, 0, 0.0))
        assert gamma == 0 and not u.any()
        if t < op.cfg.release_s:
            f_max_held = max(f_max_held, np.abs(f_h).max())
        else:
            f_max_after = max(f_max_after, np.abs(f_h).max())
        handle.step(f_h + HOLD_N_M * (x_hold - handle.x) - HOLD_N_S_M * handle.v)
    assert f_max_held >= 1.0  # the hand braked the moving handle as it let go (2.0 N)
    assert f_max_after == 0.0
    assert np.linalg.norm(handle.v) <= 1e-6
    assert np.linalg.norm(handle.x - x_hold) <= 1e-6


# -- shared control: the operator corrects the press (P2 Fig. 9) ----------------------------

F_NOMINAL_N = 5.0  # the skill's press
A_DOUGH, F0_DOUGH = 0.70, 1.22  # toy soft dough: |f_y| = (a (f_press − f0))², 7 N at 5 N
TAU_BOW_S = 0.2  # the resistance builds and fades with the bow ahead of the pin


@lru_cache(maxsize=3)
def shared(learn: float, lift_hi: float | None = None) -> dict:
    """The correct-soft phase on a toy soft dough. The student's press is the nominal 5 N less
    δy, P2 (21)-(22) driven by the device output, less a learned offset L that absorbs
    ``learn`` of each stroke's mean δy after the stroke (a learner such as P2's H); the hand's
    lift range is capped at ``lift_hi`` (m) if given."""
    c = scenario().phases[scenario().phase_index("correct-soft")].correct
    if lift_hi is not None:
        c = replace(c, lift=(c.lift[0], lift_hi))
    op = operator("correct-soft", correct=c, strokes=6)  # six strokes on the toy dough
    n = op.phase.strokes
    student, handle, corr = Student(n), Handle([0.5, -0.06, 0.2]), SharedControl()
    op.start(0.0, handle.x)
    f_n, f_e, f_m = np.array([0.0, 0.0, -F_NOMINAL_N]), np.zeros(3), np.zeros(3)
    resist, learned, sum_delta, ticks, last, rows = 0.0, 0.0, 0.0, 0, 0, []
    for i in range(int((student.t_ret + 0.5) / DT)):
        t = i * DT
        stage, stroke, phase, yd = student.at(t)
        if stroke != last and last < n:  # a stroke ends: the learner absorbs part of it
            learned += learn * sum_delta / ticks
            sum_delta, ticks, last = 0.0, 0, stroke
        f_h, gamma, u = op.step(t, DT, handle.x, handle.v, f_m, (stage, stroke, phase))
        delta = corr.step(f_n, u, gamma, DT)[2] - f_n[2]  # δy on the press, N
        if stage == ROLL:
            sum_delta, ticks = sum_delta + delta, ticks + 1
        share = min(max((t - student.t_in) / (student.t_roll - student.t_in), 0.0), 1.0)
        on = stage in (TRANSITION_IN, ROLL)
        press = share * (F_NOMINAL_N - delta - learned) if on else 0.0
        target = max(0.0, A_DOUGH * (press - F0_DOUGH)) ** 2 if stage == ROLL else 0.0
        resist += (target - resist) * DT / TAU_BOW_S
        f_e[:] = 0.0, resist * math.tanh(yd / 0.01), -press
        render_feedback(f_e, handle.v, HAPTIC, f_m)
        rows.append((t, stage, stroke, gamma, f_m[1], op.perceived[1], handle.x[2], u[2], press))
        rows[-1] += (op.lift_m,)
        handle.step(f_h + f_m)
    log = np.array(rows)
    log[:, 6] -= op.grasp[2]  # the handle's lift above the grasp height
    return {"op": op, "log": log, "student": student}


def test_shared_presses_the_button_a_reaction_time_after_the_felt_fy_exceeds_start_fy():
    run, spec = shared(0.0), scenario().operator
    op, log = run["op"], run["log"]
    t_felt = log[np.argmax(np.abs(log[:, 4]) > op.phase.correct.start_fy), 0]
    delay = op.t_gamma - t_felt
    # measured 0.232 s: the reaction time and the 5 Hz low-pass's lag (32 ms) on the rise
    assert spec.reaction_s < delay <= spec.reaction_s + 0.048
    assert not log[log[:, 0] < op.t_gamma, 3].any()


def test_shared_settles_the_felt_fy_near_the_target_within_the_lift():
    log, c = shared(0.0)["log"], shared(0.0)["op"].phase.correct
    rolling = log[:, 1] == ROLL
    peak_first = np.abs(log[rolling & (log[:, 2] == 0), 4]).max()
    assert peak_first >= 6.0  # the nominal press sticks (measured 6.60 N) until corrected
    for k in (3, 4, 5):
        on = rolling & (log[:, 2] == k)
        felt = np.abs(log[on, 5]).mean()  # measured 0.772, 0.806, 0.799 N
        assert abs(felt - c.fy_target) <= 0.05
        assert np.abs(log[on, 4]).max() <= 1.15  # measured 1.05-1.06 N (the mid-stroke felt)
        assert log[on, 8].mean() == pytest.approx(2.57, abs=0.15)  # P2 Fig. 9: "around 2N"
    lift = log[:, 6]  # the handle's, not the hand target's
    assert c.lift[0] <= lift.min() and lift.max() <= c.lift[1]  # measured −0.6 mm, 20.4 mm
    assert lift.max() >= 0.015
    # The grip holds its height against the rendered press (5 N would hold the handle 8.3 mm
    # up on the hand's 600 N/m), so u is what the hand means: measured 1.18 mm before the
    # button, 0.54 mm between the handle and the hand's target while correcting.
    pressed = log[:, 3] == 1
    assert np.abs(lift[log[:, 0] < shared(0.0)["op"].t_gamma]).max() <= 0.0018
    assert np.abs(lift[pressed] - log[pressed, 9]).max() <= 0.0008


def test_shared_lift_range_caps_the_correction():
    """A range too short for this dough: the handle stops at its end and the felt resistance
    stays above the target."""
    log = shared(0.0, 0.008)["log"]
    assert log[:, 6].max() <= 0.008 + 0.0007  # measured 0.44 mm over (the handle's lag)
    rolling = log[:, 1] == ROLL
    for k in (3, 4, 5):
        on = rolling & (log[:, 2] == k)
        assert np.abs(log[on, 5]).mean() >= 1.5  # measured 2.03 N
        assert log[on, 7].mean() == pytest.approx(200.0 * 0.008, abs=0.05)


def test_shared_effort_falls_stroke_after_stroke_as_a_learner_absorbs_the_correction():
    learning = np.array(shared(0.3)["op"].effort_per_stroke())
    alone = np.array(shared(0.0)["op"].effort_per_stroke())
    assert len(learning) == len(alone) == 6
    # measured 2.82, 1.25, 0.585, 0.367, 0.239 N over strokes 2-6 (stroke 1 is the onset)
    assert np.all(np.diff(learning[1:]) < 0.0)
    assert learning[-1] / learning[1] <= 0.13  # measured 0.085 (the scenario's bound: 0.3)
    assert alone[-1] / alone[1] >= 0.7  # alone it holds its lift: measured 0.83


def test_shared_releases_the_button_after_the_last_stroke():
    run = shared(0.3)
    op, log, student = run["op"], run["log"], run["student"]
    n = op.phase.strokes
    assert log[log[:, 2] == n - 1, 3][-1] == 1 and op.released
    assert not log[log[:, 2] >= n, 3].any()
    roll_s, onset = n * student.duration, op.t_gamma - student.t_roll
    assert op.gamma_fraction() == pytest.approx(1.0 - onset / roll_s, abs=DT / roll_s)
    assert op.gamma_fraction() >= 0.94  # measured 0.969 (the scenario's bound: 0.8)
