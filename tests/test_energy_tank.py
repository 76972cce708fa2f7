"""The student's force PID (P1 (7)) and the energy tank that passivates it (P1 refs [28], [29]),
unit by unit; the tank on the simulated Panda is in ``test_energy_tank_contact.py``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from student_station.force_control import ForceControlConfig, ForcePID
from student_station.tank import EnergyTank, TankConfig, task_energy_j

DT = 0.001


# -- EnergyTank ----------------------------------------------------------------------------------
def small_tank(**kw) -> EnergyTank:
    cfg = {"e_init_j": 1.0, "e_max_j": 2.0, "e_min_j": 0.1, "band_j": 0.2} | kw
    return EnergyTank(TankConfig(**cfg))


def balance_j(tank: EnergyTank) -> float:
    """What the level must be from the counters (energy conservation of the bookkeeping)."""
    return (
        tank.cfg.e_init_j
        + tank.refilled_j
        + tank.returned_j
        - tank.drawn_j
        - tank.discarded_j
        + tank.overdraft_j
        - tank.pending_j
    )


vec = st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3).map(np.array)
small = st.lists(st.floats(-50.0, 50.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(vec, small, st.floats(0.0, 50.0)), min_size=1, max_size=80))
def test_a_mass_gets_no_more_energy_than_the_tank_was_given(ticks):
    """Any force commands on a 2 kg point mass (zero-order hold) that other, arbitrary forces
    also push: the work the scaled commands do on it, computed here from its motion, never
    exceeds the tank's budget (e_init − e_min plus the refills) by more than the second-order
    work of those other forces along the command, which no reservation at the tick's start can
    know (the tank counts it as its overdraft)."""
    m, dt = 2.0, DT
    tank = small_tank(e_init_j=0.3)
    mobility = np.eye(3) / m
    v = np.zeros(3)
    work = refills = second_order = 0.0
    for u, f_other, dissipated in ticks:
        out, _ = tank.step(u, v, dissipated, dt, mobility)
        refills += dissipated * dt
        v_next = v + (out + f_other) / m * dt
        work += 0.5 * float(out @ (v + v_next)) * dt
        second_order += 0.5 * abs(float(out @ f_other)) / m * dt * dt
        v = v_next
        np.testing.assert_allclose(out, out @ u / max(u @ u, 1e-300) * u, atol=1e-9)
    tank.step(np.zeros(3), v, 0.0, dt)  # settle the last command
    budget = tank.cfg.e_init_j - tank.cfg.e_min_j + refills
    assert work <= budget + second_order + 1e-9, (work, budget, second_order)
    assert tank.overdraft_j <= second_order + 1e-9
    assert tank.level_j == pytest.approx(balance_j(tank), abs=1e-9)


def test_a_negative_damping_controller_gets_no_more_than_the_tank_holds():
    """A point mass under exact zero-order hold and a force controller u = +c ẋ (negative
    damping, which alone doubles the kinetic energy every 7 ticks here): with the tank, the
    energy the mass gains is at most e_init − e_min, and the bookkeeping is exact."""
    m, c = 2.0, 100.0
    for enabled in (True, False):
        tank = small_tank(e_init_j=0.5, enabled=enabled)
        v = np.array([0.0, 0.0, 0.01])
        e0 = 0.5 * m * v @ v
        for _ in range(300):
            out, _ = tank.step(c * v, v, 0.0, DT, np.eye(3) / m)
            v = v + out / m * DT
        gained = 0.5 * m * v @ v - e0
        if enabled:
            assert gained <= 0.5 - 0.1 + 1e-9
            assert gained > 0.3  # it did take what there was
            assert tank.overdraft_j < 1e-12  # the reservation is exact for a free mass
        else:
            assert gained > 1e6
            assert tank.level_j < -1e6  # the evidence of the energy it injected


def test_scale_is_one_with_a_full_tank_and_zero_at_e_min():
    u, xd = np.array([0.0, 0.0, -5.0]), np.array([0.0, 0.0, -0.1])  # pressing while moving down
    full = small_tank(e_init_j=2.0)
    out, s = full.step(u, xd, 0.0, DT)
    assert s == 1.0 and np.array_equal(out, u)
    empty = small_tank(e_init_j=0.1)
    out, s = empty.step(u, xd, 0.0, DT)
    assert s == 0.0 and not out.any()
    assert empty.level_j == 0.1
    # in between, the smoothstep over the band: half way up the band, half the command
    half = small_tank(e_init_j=0.2)
    _, s = half.step(u, xd, 0.0, DT)
    assert s == pytest.approx(0.5)


def test_returned_energy_passes_unscaled_and_raises_the_level():
    tank = small_tank(e_init_j=0.1)  # at its lower limit
    u, xd = np.array([0.0, 0.0, -5.0]), np.array([0.0, 0.0, 0.1])  # pressing, pushed back up
    for _ in range(11):
        out, s = tank.step(u, xd, 0.0, DT)
        assert s == 1.0 and np.array_equal(out, u)
    assert tank.level_j == pytest.approx(0.1 + 10 * 5.0 * 0.1 * DT)  # 10 ticks settled
    assert tank.returned_j == pytest.approx(10 * 0.5 * DT)


def test_refill_stops_at_e_max():
    tank = small_tank(e_init_j=1.99)
    zero = np.zeros(3)
    tank.step(zero, zero, 100.0, DT)  # 0.1 J offered, 0.01 J fits
    assert tank.level_j == 2.0
    refilled = tank.refilled_j
    for _ in range(10):
        tank.step(zero, zero, 100.0, DT)
    assert tank.level_j == 2.0
    assert tank.refilled_j == refilled  # σ = 0 at e_max
    down = np.array([0.0, 0.0, -0.1])
    tank.step(np.array([0.0, 0.0, -5.0]), down, 0.0, DT)  # draws 0.5 W for one tick
    tank.step(zero, down, 0.0, DT)
    assert tank.level_j == pytest.approx(2.0 - 0.5 * DT)
    tank.step(zero, zero, 100.0, DT)  # below e_max again: refilling resumes
    assert tank.level_j == 2.0


def test_disabled_tank_passes_commands_unchanged_and_goes_negative():
    tank = small_tank(enabled=False, e_init_j=0.1)
    u, xd = np.array([1.0, -2.0, -50.0]), np.array([0.01, 0.0, -1.0])
    for _ in range(100):
        out, s = tank.step(u, xd, 0.0, DT)
        assert s == 1.0 and np.array_equal(out, u)
    assert tank.level_j == pytest.approx(0.1 - 100 * float(u @ xd) * DT)  # 99 settled + 1
    assert tank.level_j < 0.0
    assert tank.state()["limited_fraction"] == 0.0


def test_tank_config_names_the_bad_field():
    with pytest.raises(ValueError, match="e_min_j"):
        TankConfig(e_min_j=-1.0)
    with pytest.raises(ValueError, match="e_init_j"):
        TankConfig(e_init_j=0.0, e_min_j=0.1)
    with pytest.raises(ValueError, match="band_j"):
        TankConfig(band_j=0.0)
    with pytest.raises(ValueError, match="e_max_j"):
        TankConfig(e_max_j=0.05, e_min_j=0.1, e_init_j=0.1)


def test_task_energy():
    assert task_energy_j(5.0, 250.0) == pytest.approx(0.05)
    assert task_energy_j(5.0, 250.0, 50.0) == pytest.approx(0.05 + 0.5 * 50.0 * 0.02**2)
    assert task_energy_j(20.0, 2000.0, 2000.0) == pytest.approx(0.2)


# -- ForcePID ------------------------------------------------------------------------------------
def close_loop(pid: ForcePID, f_ref: np.ndarray, n: int, gain=0.6, bias=-1.0) -> np.ndarray:
    """A static plant: the contact force is 60% of the command plus a −1 N disturbance."""
    f = np.zeros(3)
    for _ in range(n):
        f = gain * pid.step(f_ref, f, DT) + bias
    return f


def test_integral_action_removes_the_steady_state_error():
    f_ref = np.array([0.0, 0.0, -5.0])
    f = close_loop(ForcePID(ForceControlConfig(k_p=1.0, k_i=20.0)), f_ref, 3000)
    assert f[2] == pytest.approx(-5.0, abs=1e-3)
    f_p = close_loop(ForcePID(ForceControlConfig(k_p=1.0, k_i=0.0)), f_ref, 3000)
    assert f_p[2] == pytest.approx(-4.375)  # proportional only: f = (0.6·2 f_ref − 1)/1.6


def test_only_the_force_controlled_axes_are_commanded():
    pid = ForcePID(ForceControlConfig())
    u = pid.step(np.array([3.0, -2.0, -5.0]), np.array([1.0, 1.0, -1.0]), DT)
    assert u[0] == 0.0 and u[1] == 0.0
    assert u[2] == pytest.approx(-5.0 + 2.0 * -4.0 + 20.0 * DT * -4.0)
    xy = ForcePID(ForceControlConfig(axes=(True, True, False)))
    u = xy.step(np.array([3.0, -2.0, -5.0]), np.zeros(3), DT)
    assert u[2] == 0.0 and u[0] > 3.0 and u[1] < -2.0


def test_integral_is_clamped():
    cfg = ForceControlConfig(k_p=0.0, k_i=100.0, integral_limit_n=7.0)
    pid = ForcePID(cfg)
    for _ in range(5000):
        u = pid.step(np.array([0.0, 0.0, -20.0]), np.zeros(3), DT)  # contact lost: f_ext = 0
    assert pid.integral[2] == -7.0
    assert u[2] == pytest.approx(-27.0)
    u = pid.step(np.array([0.0, 0.0, -20.0]), np.array([0.0, 0.0, -30.0]), DT)
    assert pid.integral[2] > -7.0  # unwinds at once when the error changes sign


def test_integrate_zero_freezes_the_integral_and_scales_it_in_between():
    pid = ForcePID(ForceControlConfig(k_p=0.0, k_i=10.0))
    f_ref, f_ext = np.array([0.0, 0.0, -5.0]), np.zeros(3)
    for _ in range(100):
        pid.step(f_ref, f_ext, DT)
    held = pid.integral.copy()
    for _ in range(100):
        u = pid.step(f_ref, f_ext, DT, integrate=0.0)
    np.testing.assert_array_equal(pid.integral, held)
    assert u[2] == pytest.approx(-5.0 + held[2])
    pid.step(f_ref, f_ext, DT, integrate=0.5)
    assert pid.integral[2] - held[2] == pytest.approx(0.5 * 10.0 * DT * -5.0)
    with pytest.raises(ValueError, match="integrate"):
        pid.step(f_ref, f_ext, DT, integrate=1.5)
    pid.reset()
    assert not pid.integral.any()


def test_derivative_is_filtered_and_does_not_kick_on_the_first_tick():
    cfg = ForceControlConfig(k_p=0.0, k_i=0.0, k_d=0.1, derivative_cutoff_hz=20.0)
    pid = ForcePID(cfg)
    f_ref = np.array([0.0, 0.0, -5.0])
    assert pid.step(f_ref, np.zeros(3), DT)[2] == -5.0  # no history: no derivative
    for k in range(1, 400):  # f_ext ramps at −10 N/s: df̃/dt = +10 N/s
        u = pid.step(f_ref, np.array([0.0, 0.0, -0.01 * k]), DT)
    assert u[2] == pytest.approx(-5.0 + 0.1 * 10.0, rel=1e-3)
    # On 0.4 N white noise: the first-order low-pass (α = dt/(dt + τ)) of the finite difference
    # has std (α/dt) σ √(2/(2 − α)): 46 N/s at 20 Hz instead of the raw difference's 566 N/s.
    pid = ForcePID(cfg)
    rng = np.random.default_rng(1)
    noisy = [pid.step(f_ref, rng.normal(0.0, 0.4, 3), DT)[2] for _ in range(4000)]
    alpha = DT / (DT + 1.0 / (2.0 * np.pi * 20.0))
    expected = 0.1 * (alpha / DT) * 0.4 * np.sqrt(2.0 / (2.0 - alpha))
    assert np.std(noisy) == pytest.approx(expected, rel=0.1)


def test_force_config_names_the_bad_field():
    with pytest.raises(ValueError, match="k_p"):
        ForceControlConfig(k_p=-1.0)
    with pytest.raises(ValueError, match="k_i"):
        ForceControlConfig(k_i=float("nan"))
    with pytest.raises(ValueError, match="axes"):
        ForceControlConfig(axes=(True, False))
    with pytest.raises(ValueError, match="derivative_cutoff_hz"):
        ForceControlConfig(derivative_cutoff_hz=0.0)
