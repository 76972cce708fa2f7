"""The rolling student in the closed loop on the simulated Panda (P2 §IV): the phenomena of P2's
dough experiment, the Kalman filter on the real arm, the transitions of P2
(20), the hybrid controller's selection, determinism and the arm's safety.

Every run is one ``run_solo`` phase (``tests.rolling_runs``), simulated once per process and
shared by the tests that read it. Forces are the KF-filtered sensed force over the ROLL stage,
as P2 measures them, unless a test says otherwise. The bounds are the measured figures with a
margin that a 1.5× regression crosses, or P2's threshold where it is tighter.
"""

from __future__ import annotations

import numpy as np

from student_station.rolling.arm import RollingArmConfig
from student_station.rolling.controller import RollingControlConfig, Stage
from tests.rolling_runs import (
    STROKES,
    Spec,
    column,
    command_step,
    force,
    longest_above,
    simulate,
    solo,
    stage,
    thinning,
    true_force,
)

MEDIUM = Spec(1200.0, 5.0)  # the demonstration's dough and force
SOFT = Spec(450.0, 5.0)  # soft-a under the demonstrated force: stuck
SOFT_LIGHT = Spec(470.0, 2.0)  # soft-c under the corrected force
STIFF = Spec(2500.0, 5.0)
PRESS = Spec(1200.0, 5.0, amplitude_m=0.0, duration_s=2.0, strokes=1)  # a steady 5 N press
SWITCH = Spec(1200.0, 5.0, t_s=0.0)  # the ablation: an instantaneous switch
RAISED = Spec(1200.0, 5.0, dz_m=0.005, dx_m=0.005)  # the reference 5 mm higher and along x
LOWERED = Spec(1200.0, 5.0, dz_m=-0.005)
THICK = Spec(1200.0, 5.0, thickness_m=0.025)  # the dough's top 5 mm higher, the same reference

CONTROL = RollingControlConfig()
STUCK_FY_N, STUCK_S = CONTROL.stuck_fy_n, CONTROL.stuck_s  # P2 Fig. 8: 6 N, 0.1 s
SUCCESS_FY_N = 2.0  # P2 Fig. 10
FINISHED = 0.15  # scenarios/dough.toml's finished_thinning


def fy_max(spec: Spec) -> float:
    run = solo(spec)
    return float(np.abs(column(run, "f_kf_y", stage(run, Stage.ROLL))).max())


def roll_mean(spec: Spec, name: str) -> float:
    run = solo(spec)
    return float(column(run, name, stage(run, Stage.ROLL)).mean())


def strokes_rolled(spec: Spec) -> int:
    """How many strokes the ROLL stage reached (the last one's index + 1)."""
    run = solo(spec)
    return int(column(run, "stroke", stage(run, Stage.ROLL))[-1]) + 1


def stuck_s(spec: Spec) -> float:
    run = solo(spec)
    return longest_above(column(run, "f_kf_y", stage(run, Stage.ROLL)), STUCK_FY_N)


def assert_success(spec: Spec, fy_limit_n: float, thinning_min: float) -> None:
    """P2's success: the filtered |f_y| stays under ``fy_limit_n``, the pin never sticks, the
    roll runs its strokes and the rolled zone thins by ``thinning_min`` at least."""
    run = solo(spec)
    assert fy_max(spec) < fy_limit_n
    assert not run.stuck and stuck_s(spec) == 0.0
    assert strokes_rolled(spec) == STROKES
    assert thinning(run) >= thinning_min


# the P2 phenomena in the closed loop


def test_medium_dough_rolls_at_5n():
    # measured: f_y max 1.63 N, f_z mean −5.024 N, 30.6% thinner
    assert_success(MEDIUM, SUCCESS_FY_N, 0.21)
    assert abs(roll_mean(MEDIUM, "f_kf_z") + 5.0) <= 0.05


def test_soft_dough_sticks_at_5n_and_the_roll_is_given_up():
    # measured: f_y max 7.00 N, above 6 N for 0.41 s, stuck at 3.22 s in the first stroke
    run = solo(SOFT)
    assert STUCK_FY_N < fy_max(SOFT) <= 9.0
    assert stuck_s(SOFT) >= STUCK_S
    assert -6.0 <= roll_mean(SOFT, "f_kf_z") <= -4.0  # the demonstrated force
    # given up stuck_retreat_s after sticking, in the first of its three strokes
    st, t = column(run, "stage"), column(run, "t")
    out = t[np.flatnonzero(st == Stage.TRANSITION_OUT)[0]]
    assert abs(out - (run.t_stuck_s + CONTROL.stuck_retreat_s)) <= 0.002
    assert strokes_rolled(SOFT) == 1
    assert st[-1] == Stage.DONE


def test_soft_dough_rolls_at_2n():
    # measured: f_y max 0.86 N, 27.4% thinner
    assert_success(SOFT_LIGHT, 1.0, 0.19)


def test_stiff_dough_is_not_finished_at_5n():
    # measured: f_y max 0.45 N, the rolled zone unchanged (< 1e-4)
    run = solo(STIFF)
    assert abs(thinning(run)) < 0.02
    assert fy_max(STIFF) <= 0.65
    assert not run.stuck and strokes_rolled(STIFF) == STROKES


# the Kalman filter on the arm


def test_kalman_filter_cuts_the_sensor_noise_on_a_steady_press():
    # f_true is the noise-free sensed force of this run's own trajectory (f_raw less the
    # redrawn noise): a run with force_noise_n = 0 follows another trajectory (the noise feeds
    # back through the force loop: its z force differs by 0.06 N std over the stretch)
    run = solo(PRESS)
    f_true = true_force(PRESS, run)
    assert np.abs(f_true[stage(run, Stage.HOVER)]).max() < 1e-12  # the noise redrawn exactly
    t = column(run, "t")
    roll = stage(run, Stage.ROLL)
    steady = roll & (t >= t[roll][0] + 0.5)  # the last 1.5 s of the 2 s press
    kf = force(run, "f_kf")[steady] - f_true[steady]
    raw = force(run, "f_raw")[steady] - f_true[steady]
    # measured: 0.094, 0.089, 0.099 N against 0.40, 0.39, 0.39 N (×4.2, ×4.4, ×4.0)
    assert np.all(kf.std(axis=0) <= raw.std(axis=0) / 3.0)
    assert np.all(kf.std(axis=0) <= 0.14)
    assert np.all(raw.std(axis=0) >= 0.9 * RollingArmConfig().force_noise_n)


# the transitions of P2 (20)


def test_transitions_spread_the_command_over_t():
    # measured on medium: 0.049 N a tick in, 0.045 N out; f_z overshoot 1.37 N; |f_y| 0.43 N
    # in, 1.07 N out
    run = solo(MEDIUM)
    t_s = CONTROL.transition.t_s
    for which in (Stage.TRANSITION_IN, Stage.TRANSITION_OUT):
        ticks = stage(run, which).sum()
        assert abs(ticks * 0.001 - t_s) <= 0.0015
        assert np.abs(column(run, "f_kf_y", stage(run, which))).max() <= 1.6
    assert command_step(run, Stage.APPROACH, Stage.ROLL) <= 0.065
    assert command_step(run, Stage.ROLL, Stage.RETREAT) <= 0.065
    # the pressing force's overshoot past f_d, in the true force (the filter's noise is no
    # overshoot), over the blend and the first half second of the roll
    t, st = column(run, "t"), column(run, "stage")
    t_roll = t[st == Stage.ROLL][0]
    landing = (st == Stage.TRANSITION_IN) | ((st == Stage.ROLL) & (t < t_roll + 0.5))
    f_z = true_force(MEDIUM, run)[landing, 2]
    assert f_z.max() < 0.0  # pressing throughout
    assert -f_z.min() - MEDIUM.press_n <= max(1.5, 0.3 * MEDIUM.press_n)


def test_an_instant_switch_steps_the_command_and_still_rolls():
    # measured: 4.14 N in one tick in, 4.93 N out (against 0.049 and 0.045 N blended)
    run, blended = solo(SWITCH), solo(MEDIUM)
    for before, after in ((Stage.APPROACH, Stage.ROLL), (Stage.ROLL, Stage.RETREAT)):
        assert command_step(run, before, after) >= 5.0 * command_step(blended, before, after)
    # T = 0 closes each window at once: one tick in, none out, and the roll runs through
    assert stage(run, Stage.TRANSITION_IN).sum() == 1
    assert column(run, "stage")[-1] == Stage.DONE
    assert strokes_rolled(SWITCH) == STROKES and not run.stuck


# the selection M_p = diag(1, 1, 0) in ROLL


def test_z_is_force_controlled():
    # measured: f_z mean moves 0.0007 N (+5 mm), 0.0003 N (−5 mm), 0.004 N (dough +5 mm);
    # the pin's mean height 0.007 mm, 0.027 mm, and +4.38 mm (it rides the thicker dough)
    f_z, z = roll_mean(MEDIUM, "f_kf_z"), roll_mean(MEDIUM, "z")
    for spec in (RAISED, LOWERED):
        assert abs(roll_mean(spec, "f_kf_z") - f_z) < 0.05
        assert abs(roll_mean(spec, "z") - z) < 0.0005
    assert abs(roll_mean(THICK, "f_kf_z") - f_z) < 0.05
    assert 0.003 <= roll_mean(THICK, "z") - z <= 0.006


def test_x_is_position_controlled():
    # measured: the pin's mean x moves 5.00004 mm for the reference's 5 mm
    shift = roll_mean(RAISED, "x") - roll_mean(MEDIUM, "x")
    assert abs(shift - RAISED.dx_m) <= 0.01 * RAISED.dx_m


# determinism


def test_the_same_run_is_bit_identical():
    again = simulate(SOFT)
    assert np.array_equal(again.trace, solo(SOFT).trace)
    assert np.array_equal(again.dough.h, solo(SOFT).dough.h)


def test_another_noise_seed_changes_the_trace_not_the_verdicts():
    for spec in (MEDIUM, SOFT):
        other = spec._replace(seed=1)
        a, b = force(solo(spec), "f_raw"), force(solo(other), "f_raw")
        n = min(len(a), len(b))
        assert np.abs(a[:n] - b[:n]).max() > 0.5  # another noise stream
        assert solo(other).stuck == solo(spec).stuck
    assert_success(MEDIUM._replace(seed=1), SUCCESS_FY_N, 0.21)
    assert stuck_s(SOFT._replace(seed=1)) >= STUCK_S
    assert strokes_rolled(SOFT._replace(seed=1)) == 1


# safety


def test_no_reflex_crosses_in_the_normal_runs():
    for spec in (MEDIUM, SOFT_LIGHT, STIFF, PRESS, SWITCH, RAISED, LOWERED, THICK):
        assert solo(spec).crossings == []


def test_the_stuck_pin_retreats_off_the_dough_within_the_force_limit():
    # measured: lifted 38.5 mm after the roll, 8.7 mm above the bow's top; peak force 9.1 N
    # filtered, 22.4 N in the true force (a tick as the pin bottoms out on the table)
    run = solo(SOFT)
    assert run.crossings == []
    st, z = column(run, "stage"), column(run, "z")
    z_out = z[np.flatnonzero(st == Stage.TRANSITION_OUT)[-1]]
    assert z[-1] - z_out >= 0.9 * CONTROL.retreat_m
    bottom = z[-1] - RollingArmConfig().roller.radius_m
    assert bottom > run.dough.table_z + run.dough.h.max()  # above the dough's highest point
    limit = RollingArmConfig().safety.force_max_n
    f_kf = np.linalg.norm(force(run, "f_kf"), axis=1).max()
    assert f_kf <= 13.0 and f_kf < limit
    assert np.linalg.norm(true_force(SOFT, run), axis=1).max() < limit
