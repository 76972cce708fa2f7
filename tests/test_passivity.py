"""The TDPA observers and controllers (common.passivity), offline: energy bookkeeping, the
controllers' dissipation, restarts."""

from __future__ import annotations

import numpy as np
import pytest

from common.passivity import StudentPassivity, TdpaConfig, TeacherPassivity

DT = 1e-3
ON = TdpaConfig(enabled=True)
OFF = TdpaConfig(enabled=False)


def test_a_fast_channel_needs_almost_no_controller():
    """One tick of delay each way, smooth signals: the ends balance, and the controllers take
    out a negligible share of the energy that flows."""
    teacher, student = TeacherPassivity(ON), StudentPassivity(ON)
    e_in_t = e_in_s = 0.0  # what each end last received from the other (one tick old)
    changed = 0.0  # the largest change of the rendering, relative to the force
    for k in range(5000):
        t = k * DT
        f_ext = np.array([0.0, 0.0, -12.0 + 6.0 * np.cos(2.4 * t)])
        v = np.array([0.05 * np.cos(2.4 * t), 0.0, 0.01 * np.sin(3.1 * t)])
        f_render = teacher.step(-f_ext, np.zeros(3), v, e_in_s, DT)
        student.step(v, np.zeros(3), f_ext, v, 1.0, e_in_t, 0.0, DT)
        changed = max(changed, float(np.abs(f_render + f_ext).max()) / float(np.abs(f_ext).max()))
        e_in_t, e_in_s = teacher.port.e_in, student.port.e_in
    flowed = teacher.port.e_in + student.port.e_in
    assert flowed > 0.05  # energy did flow both ways
    assert teacher.port.e_in == pytest.approx(student.port.e_out + student.port.dissipated_j)
    dissipated = teacher.port.dissipated_j + student.port.dissipated_j
    assert dissipated < 0.01 * flowed
    # a tick of delay leaves the rendering one tick's growth short, never more
    assert changed < 0.02
    assert min(teacher.port.min_observed_j, student.port.min_observed_j) >= -1e-12


def test_the_teacher_controller_dissipates_exactly_the_excess():
    """With no energy from the student, a rendering that would push the hand gets damped along
    the velocity so that the observed energy stays at zero; it never reverses the force."""
    teacher = TeacherPassivity(ON)
    v = np.array([0.0, 0.0, 0.1])  # the handle moves up with the rendered (upward) force
    f = teacher.step(np.array([1.0, 0.0, 10.0]), np.zeros(3), v, 0.0, DT)
    np.testing.assert_allclose(f, [1.0, 0.0, 0.0], atol=1e-12)  # the component along v is gone
    assert teacher.port.observed_j == pytest.approx(0.0, abs=1e-15)
    assert teacher.port.dissipated_j == pytest.approx(10.0 * 0.1 * DT)
    # with 0.5 mJ from the student, half of the tick's 1 mJ is let through
    teacher2 = TeacherPassivity(ON)
    f2 = teacher2.step(np.array([0.0, 0.0, 10.0]), np.zeros(3), v, 0.5e-3, DT)
    assert f2[2] == pytest.approx(5.0)
    assert teacher2.port.observed_j == pytest.approx(0.0, abs=1e-15)


def test_observers_without_controllers_show_the_deficit():
    teacher = TeacherPassivity(OFF)
    f = teacher.step(np.array([0.0, 0.0, 10.0]), np.zeros(3), np.array([0.0, 0.0, 0.1]), 0.0, DT)
    assert f[2] == 10.0
    assert teacher.port.min_observed_j == pytest.approx(-1e-3)


def test_the_student_bends_its_reference_and_keeps_the_drift():
    """The reference driving the robot into its contact with no energy from the teacher: the
    admittance controller cancels the motion along the force and the offset is kept."""
    student = StudentPassivity(ON)
    f_ext = np.array([0.0, 0.0, -10.0])
    xd_d = np.array([0.05, 0.0, -0.02])  # the teacher moves sideways and down
    drift, v_d, damping = student.step(xd_d, np.zeros(3), f_ext, np.zeros(3), 1.0, 0.0, 0.0, DT)
    np.testing.assert_allclose(v_d, [0.05, 0.0, 0.0], atol=1e-12)  # only the pressing is removed
    np.testing.assert_allclose(drift, [0.0, 0.0, 0.02 * DT], atol=1e-15)
    np.testing.assert_allclose(damping, 0.0)
    assert student.port.observed_j == pytest.approx(0.0, abs=1e-15)
    # lifting off (the reference moves out of the contact) puts energy in: nothing is changed
    _, v_up, _ = student.step(-xd_d, np.zeros(3), f_ext, np.zeros(3), 1.0, 0.0, 0.0, DT)
    assert student.port.e_in > 0.0


def test_the_student_damps_a_forwarded_force_with_no_energy_behind_it():
    student = StudentPassivity(ON)
    xd = np.array([0.0, 0.1, 0.0])
    f_d = np.array([0.0, 5.0, 0.0])  # pushes the robot along its motion: 0.5 W out
    _, _, damping = student.step(np.zeros(3), f_d, np.zeros(3), xd, 1.0, 0.0, 0.2e-3, DT)
    # 0.2 mJ available of the tick's 0.5 mJ: damping takes the other 0.3 mJ
    assert float(damping @ xd) * DT == pytest.approx(-0.3e-3)
    assert student.force_port.observed_j == pytest.approx(0.0, abs=1e-15)


def test_the_drift_is_returned_when_it_costs_nothing():
    """Out of contact the drift returns at 1/drift_return_s."""
    student = StudentPassivity(ON)
    student.drift = np.array([0.0, 0.0, 0.01])
    n = int(ON.drift_return_s / DT)
    for _ in range(n):
        student.step(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 1.0, 0.0, 0.0, DT)
    assert student.drift[2] == pytest.approx(0.01 * np.exp(-1.0), rel=0.01)


def test_a_restarted_peer_is_observed_from_its_first_message():
    """A peer whose counters restart from 0 is not a huge deficit."""
    teacher = TeacherPassivity(ON)
    v = np.array([0.0, 0.0, 0.1])
    for _ in range(100):  # 5 J came from the student and 0.1 J went out
        teacher.step(np.array([0.0, 0.0, 1.0]), np.zeros(3), v, 5.0, DT)
    teacher.port.restart(0.0)  # the student restarted
    f = teacher.step(np.array([0.0, 0.0, 1.0]), np.zeros(3), v, 0.0, DT)
    assert f[2] == pytest.approx(0.0)  # no energy from the new peer yet: damped
    assert teacher.port.observed_j == pytest.approx(0.0, abs=1e-15)


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="drift_return_s"):
        TdpaConfig(drift_return_s=0.0)
    with pytest.raises(ValueError, match="max_drift_m"):
        TdpaConfig(max_drift_m=float("nan"))
