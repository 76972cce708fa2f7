"""The energy tank on the simulated Panda: the experiment of Schindlbeck & Haddadin (ICRA 2015) —
a 250 N/m contact, a desired force of 5 N, and the tank's initial energy deciding whether the
force is regulated — and an aggressive force gain that makes the contact chatter without the
tank.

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

from common.panda import PandaConfig
from common.robot import Robot
from common.sim import SceneConfig
from common.task_control import PostureConfig
from student_station.force_control import ForceControlConfig, ForcePID
from student_station.tank import EnergyTank, TankConfig, task_energy_j

DT = 0.001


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
