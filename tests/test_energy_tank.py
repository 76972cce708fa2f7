"""The student's force PID (P1 (7)) and the energy tank that passivates it (P1 refs [28], [29]).

Unit tests of :class:`EnergyTank` and :class:`ForcePID`, then, on the simulated Panda, the
experiment of Schindlbeck & Haddadin (ICRA 2015): a 250 N/m contact, a desired force of 5 N,
and the tank's initial energy deciding whether the force is regulated; and an aggressive force
gain that makes the contact chatter without the tank.

The simulated rig (:func:`press`): the SR's sponge pad just touching the table, at rest, with
zero force. Impedance (P1 (6)) stiff in x-y (2 kN/m, 100 N s/m) and compliant in the
force-controlled z (50 N/m, 100 N s/m, as in Schindlbeck & Haddadin the force direction is
compliant; the small stiffness holds the pose when the force controller is held back; the
reference is at rest, so P1 (6) has no feed-forward and is computed here with per-axis gains),
plus u_f of P1 (7) scaled by the tank; f_ext with 0.4 N of noise per axis, as the station senses
it; the tank is given Λ⁻¹ (see :meth:`EnergyTank.step`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.panda import PandaConfig
from common.robot import Robot
from common.sim import SceneConfig
from common.task_control import PostureConfig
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


# -- the simulated contact -----------------------------------------------------------------------
# Tool height (m) at which the sponge pad, hanging 0.3 mm out under its weight, just touches the
# table (z = 0.20 m): the pad face is at the tool site and the contact acts from its 2 mm margin.
# Measured on the 250 N/m pad: at 0.2023 m the rest force is −0.02 N, at 0.2024 m there is no
# contact. (The stiffer 2 kN/m pad hangs out 0.16 mm: it starts 0.2 mm above the table.) The
# first 0.49 N of contact force is the pad's weight coming to rest on the table.
Z_TOUCH_M = 0.2024
K_XY, D_XY, K_Z, D_Z = 2000.0, 100.0, 50.0, 100.0
F_D = 5.0  # N, the desired normal force (pressing down: f_ref,z = −5 N)
K_ENV = 250.0  # N/m
# Tank of the reproduction: a 5 mJ band (a tenth of the task energy), a floor e_min > 0.
TANK_MIN_J, TANK_BAND_J, TANK_MAX_J = 0.05, 0.005, 2.0
TASK_J = task_energy_j(F_D, K_ENV, K_Z)  # 0.06 J
# Case (iii)'s margin: the losses the tank does not recycle, measured 0.015 J in case (iii):
# the sponge's own damper 0.0127 J, joint friction and the orientation damper 0.0023 J.
MARGIN = 0.25


@dataclass
class Pressed:
    fz: np.ndarray  # (n,) contact force, noise-free estimate (N; −5 = pressing with 5 N)
    z: np.ndarray  # (n,) tool height (m)
    zd: np.ndarray  # (n,) tool vertical velocity (m/s)
    level: np.ndarray  # (n,) tank level (J) after each tick
    tank: EnergyTank
    work_j: float  # net work u_f did on the robot, Σ u_f·(ẋ_k + ẋ_k+1)/2 dt (tank or not)


def press(
    tank: TankConfig,
    pid: ForceControlConfig,
    k_env: float = K_ENV,
    ticks: int = 3000,
    seed: int = 0,
) -> Pressed:
    """The SR starts at rest with its pad just touching the table and regulates f_z = −F_D."""
    robot = Robot(
        PandaConfig(),
        SceneConfig(table=True, sponge_stiffness_n_m=k_env),
        PostureConfig(),
        (0.45, 0.0, Z_TOUCH_M),
    )
    rng = np.random.default_rng(seed)
    K, D = np.diag([K_XY, K_XY, K_Z]), np.diag([D_XY, D_XY, D_Z])
    force, energy = ForcePID(pid), EnergyTank(tank)
    x_ref, zero = robot.x.copy(), np.zeros(3)
    f_ref = np.array([0.0, 0.0, -F_D])
    out = {k: np.empty(ticks) for k in ("fz", "z", "zd", "level")}
    scale, work, u_prev, xd_prev = 1.0, 0.0, zero, zero
    for i in range(ticks):
        robot.sense()
        f_true = robot.contact_force()
        x, xd, Lam = robot.x, robot.xd, robot.dyn.Lambda
        work += 0.5 * float(u_prev @ (xd_prev + xd)) * robot.dt
        e_v = zero - xd  # ẋ̃ = ẋ_ref − ẋ
        u_m = K @ (x_ref - x) + D @ e_v  # P1 (6) at rest (ẋ_ref = ẍ_ref = 0), per-axis gains
        u_f = force.step(f_ref, f_true + rng.normal(0.0, 0.4, 3), robot.dt, integrate=scale)
        u_f, scale = energy.step(u_f, xd, float(e_v @ D @ e_v), robot.dt, np.linalg.inv(Lam))
        robot.command(u_m + u_f)
        robot.step()
        u_prev, xd_prev = u_f, xd.copy()
        out["fz"][i], out["z"][i], out["zd"][i] = f_true[2], x[2], xd[2]
        out["level"][i] = energy.level_j
    return Pressed(**out, tank=energy, work_j=work)


def schindlbeck_tank(e_init_j: float) -> TankConfig:
    return TankConfig(e_init_j=e_init_j, e_max_j=TANK_MAX_J, e_min_j=TANK_MIN_J, band_j=TANK_BAND_J)


def settling_s(fz: np.ndarray, tol: float = 0.3) -> float:
    """Time after which |f_z + F_D| stays within ``tol``."""
    bad = np.nonzero(np.abs(fz + F_D) > tol)[0]
    return 0.0 if bad.size == 0 else (bad[-1] + 1) * DT


CASES = {
    "(i) enough energy": schindlbeck_tank(1.0),
    "(ii) at e_min": schindlbeck_tank(TANK_MIN_J),
    "(iii) e_min + task energy": schindlbeck_tank(TANK_MIN_J + (1.0 + MARGIN) * TASK_J),
}


@pytest.fixture(scope="module")
def schindlbeck() -> dict[str, Pressed]:
    pid = ForceControlConfig()  # the defaults: k_p = 2, k_i = 20 /s
    return {name: press(cfg, pid, ticks=4000) for name, cfg in CASES.items()}


def final_force(run: Pressed) -> float:
    return -float(run.fz[-500:].mean())  # last 0.5 s, magnitude of the pressing force


def test_schindlbeck_regulates_with_enough_energy(schindlbeck):
    run = schindlbeck["(i) enough energy"]
    assert final_force(run) == pytest.approx(F_D, abs=0.3)
    assert settling_s(run.fz) < 2.0  # measured 0.95 s, after an overshoot to 6.8 N
    assert run.tank.min_level_j > 0.8  # never limited
    assert run.tank.limited_ticks == 0


def test_schindlbeck_tank_at_e_min_does_not_regulate_and_stays_passive(schindlbeck):
    run = schindlbeck["(ii) at e_min"]
    assert final_force(run) < 1.0  # far from 5 N: no energy, no force (measured 0.00 N)
    assert np.abs(run.fz).max() < 1.0
    assert run.tank.min_level_j >= TANK_MIN_J
    assert run.work_j <= 1e-4  # the force controller did no net work on the robot


def test_schindlbeck_task_energy_restores_regulation(schindlbeck):
    run = schindlbeck["(iii) e_min + task energy"]
    assert final_force(run) == pytest.approx(F_D, abs=0.3)
    assert run.tank.min_level_j >= TANK_MIN_J
    # it spent what it was given: within the band of its lower limit at the end
    assert run.tank.level_j < TANK_MIN_J + TANK_BAND_J
    # without the margin the force falls short: the task energy alone is not enough
    short = press(schindlbeck_tank(TANK_MIN_J + TASK_J), ForceControlConfig(), ticks=4000)
    assert final_force(short) < F_D - 0.3


# The deterministic runs' own figures: force error (N), settling time (s), energy the force
# controller drew (J). Each is held to 1.5× its value (the error to 0.1 N more), so that a 2×
# regression fails.
SCHINDLBECK_MEASURED = {
    "(i) enough energy": (0.01, 0.95, 0.363),
    "(iii) e_min + task energy": (0.17, 0.20, 0.212),
}


def test_schindlbeck_table(schindlbeck):
    print(f"\nSchindlbeck & Haddadin on the simulated Panda: k_env = {K_ENV:g} N/m, f_d = {F_D} N,")
    print(f"task energy {TASK_J * 1e3:.0f} mJ (k_imp,z = {K_Z:g} N/m), e_min = {TANK_MIN_J} J,")
    print("force: mean of the last 0.5 s of 4 s (noise-free estimate); settle: |error| <= 0.3 N")
    print("| case | force N | error N | settle s | tank start J | end J | min J |", end="")
    print(" drawn J | returned J | refilled J |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, run in schindlbeck.items():
        f, t = final_force(run) + 0.0, run.tank
        settle = settling_s(run.fz)
        settle_s = "never" if settle >= run.fz.size * DT else f"{settle:.2f}"
        print(
            f"| {name} | {f:.2f} | {F_D - f:+.2f} | {settle_s} | "
            f"{t.cfg.e_init_j:.4f} | {t.level_j:.4f} | {t.min_level_j:.4f} | {t.drawn_j:.4f} | "
            f"{t.returned_j:.4f} | {t.refilled_j:.4f} |"
        )
    for name, (error_n, settle_s, drawn_j) in SCHINDLBECK_MEASURED.items():
        run = schindlbeck[name]
        assert abs(F_D - final_force(run)) <= 1.5 * error_n + 0.1, name
        assert settling_s(run.fz) <= 1.5 * settle_s, name
        assert drawn_j / 1.5 <= run.tank.drawn_j <= 1.5 * drawn_j, name
    assert schindlbeck["(ii) at e_min"].tank.drawn_j < 1e-4


# -- an aggressive force gain --------------------------------------------------------------------
# On the station's 2 kN/m sponge, an integral gain 4× the default (k_i = 80 /s) makes the
# contact loop unstable: a PI force loop on a mass-spring has the Routh bound
# k_i < D (1 + k_p + K_z/k_env)/m, here 110 N s/m · 3.0/(5-8 kg) = 40-60 /s. (The proportional
# and derivative gains only stiffen or damp the contact: up to k_p = 100 or k_d = 2 s they did
# not destabilise it.) Without the tank it settles into a limit cycle, bounded by the integral
# clamp, in which the pad leaves the table 40% of the time. The tank is the default one: its
# 0.9 J above e_min lasts about 4 s of chattering, then it holds the loop.
AGGRESSIVE = ForceControlConfig(k_p=2.0, k_i=80.0)
K_SPONGE = 2000.0


@pytest.fixture(scope="module")
def aggressive() -> dict[str, Pressed]:
    return {
        name: press(cfg, AGGRESSIVE, k_env=K_SPONGE, ticks=8000)
        for name, cfg in (("tank", TankConfig()), ("no tank", TankConfig(enabled=False)))
    }


@dataclass
class Contact:
    max_force_n: float
    last_std_n: float  # force std over the last 2 s
    last_max_n: float  # max |f| over the last 2 s
    off_table: float  # fraction of the last 2 s without contact
    last_max_speed: float  # max |ż| over the last 2 s (m/s)
    max_depth_m: float  # deepest tool position below the touching height
    work_j: float  # net work u_f did on the robot
    level_j: float
    min_level_j: float


def contact(run: Pressed) -> Contact:
    last = slice(-2000, None)
    return Contact(
        float(np.abs(run.fz).max()),
        float(run.fz[last].std()),
        float(np.abs(run.fz[last]).max()),
        float(np.mean(np.abs(run.fz[last]) < 1e-6)),
        float(np.abs(run.zd[last]).max()),
        Z_TOUCH_M - float(run.z.min()),
        run.work_j,
        run.tank.level_j,
        run.tank.min_level_j,
    )


def test_aggressive_gain_is_capped_by_the_tank(aggressive):
    on, off = contact(aggressive["tank"]), contact(aggressive["no tank"])
    tank = aggressive["tank"].tank
    # with the tank: never below e_min, the contact bounded and, once the budget is spent, calm
    assert on.min_level_j >= tank.cfg.e_min_j
    assert tank.overdraft_j < 1e-6
    assert on.max_force_n < 20.0
    assert np.abs(aggressive["tank"].zd).max() < 0.3
    assert on.max_depth_m < 0.01  # of the sponge's 30 mm travel
    assert on.last_std_n < 0.5 and on.last_max_n < 7.0 and on.off_table == 0.0
    assert on.work_j < tank.cfg.e_init_j - tank.cfg.e_min_j + tank.refilled_j + 1e-6
    # without it: still chattering at the end, far more energy injected, the level negative
    assert off.last_std_n > 3.0 and off.off_table > 0.2
    assert off.last_max_n > on.last_max_n + 5.0
    assert off.last_max_speed > 2.0 * on.last_max_speed
    assert off.work_j > 2.0 * on.work_j
    assert off.level_j < 0.0


# Measured: largest force (N) and the work of u_f (J) with the tank; the force swing of the last
# 2 s (N) and the work (J) without it. Held to 1.5× (the swing to 1/1.5: it must stay there).
AGGRESSIVE_MEASURED = {"tank": (14.6, 4.38), "no tank": (5.60, 9.92)}


def test_aggressive_gain_table(aggressive):
    print(f"\nAggressive gain k_p = {AGGRESSIVE.k_p:g}, k_i = {AGGRESSIVE.k_i:g} /s on the")
    print(f"{K_SPONGE:g} N/m sponge, f_d = {F_D} N, 8 s; default tank {TankConfig()}")
    print(
        "| case | max f N | depth mm | last 2 s: f std N | max f N | off table | max ż m/s |",
        end="",
    )
    print(" work of u_f J | tank end J | min J |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, run in aggressive.items():
        c = contact(run)
        print(
            f"| {name} | {c.max_force_n:.1f} | {1e3 * c.max_depth_m:.1f} | {c.last_std_n:.2f} | "
            f"{c.last_max_n:.1f} | "
            f"{c.off_table:.0%} | {c.last_max_speed:.3f} | {c.work_j:.2f} | {c.level_j:.2f} | "
            f"{c.min_level_j:.2f} |"
        )
    on, off = contact(aggressive["tank"]), contact(aggressive["no tank"])
    max_f, work_on = AGGRESSIVE_MEASURED["tank"]
    assert on.max_force_n <= 1.5 * max_f and on.work_j <= 1.5 * work_on
    swing, work_off = AGGRESSIVE_MEASURED["no tank"]
    assert off.last_std_n >= swing / 1.5 and off.work_j >= work_off / 1.5
