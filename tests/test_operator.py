"""The scripted operator: spring-damper law, approach blend, hands-off, and a physical outcome."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.errors import ConfigError
from common.scenario import Scenario, load_scenario, parse_scenario
from teacher_station.operator import OperatorConfig, ScriptedOperator, smoothstep

PAPER = Path(__file__).resolve().parent.parent / "scenarios" / "paper.toml"


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(PAPER)


def shape_xy(scenario: Scenario, i: int, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Demonstrated x-y target and its time derivative of skill i at time t."""
    s = scenario.skills[i]
    theta = s.omega * (t - s.t_start)
    return np.array(scenario.center) + s.position(theta), s.omega * s.position_rate(theta)


PLAIN = OperatorConfig(correct_periods=0.0)  # the hand's law without its correction


def test_spring_damper_law_mid_demo(paper):
    op = ScriptedOperator(paper, PLAIN)
    x0 = np.array([0.4, 0.02, 0.1])
    op.step(0.0, x0, np.zeros(3))  # grasp
    t = 10.0
    x_t, xd_t = np.array([0.47, -0.03, 0.12]), np.array([0.05, -0.1, 0.02])
    out = op.step(t, x_t, xd_t)
    target, target_rate = shape_xy(paper, 0, t)
    fz_demo = paper.skills[0].fz.value(2.4 * t)
    assert out.hands_on and out.skill == 0
    assert out.theta == pytest.approx(2.4 * t)
    np.testing.assert_allclose(out.x_hand, [*target, 0.12], atol=1e-15)
    expected_xy = 600.0 * (target - x_t[:2]) + 40.0 * (target_rate - xd_t[:2])
    np.testing.assert_allclose(out.f_h[:2], expected_xy, rtol=1e-12, atol=1e-12)
    assert out.f_h[2] == pytest.approx(fz_demo - 40.0 * 0.02, abs=1e-12)


def test_z_damping_override(paper):
    op = ScriptedOperator(paper, OperatorConfig(z_damping=5.0))
    op.step(0.0, np.zeros(3), np.zeros(3))
    out = op.step(3.0, np.zeros(3), np.array([0.0, 0.0, -0.1]))
    assert out.f_h[2] == pytest.approx(paper.skills[0].fz.value(2.4 * 3.0) + 0.5, abs=1e-12)


def test_the_arm_stiffens_beyond_its_reach(paper):
    """Within reach_m of the grasp height the hand is a pure force in z; beyond, a spring."""
    op = ScriptedOperator(paper, OperatorConfig(reach_m=0.1, reach_stiffness=1000.0))
    op.step(0.0, np.array([0.45, 0.0, 0.2]), np.zeros(3))  # grasp at z = 0.2
    t = 10.0
    fz_demo = paper.skills[0].fz.value(2.4 * t)
    inside = op.step(t, np.array([0.45, 0.0, 0.12]), np.zeros(3))
    assert inside.f_h[2] == pytest.approx(fz_demo, abs=1e-12)
    below = op.step(t, np.array([0.45, 0.0, 0.05]), np.zeros(3))  # 5 cm past the reach
    assert below.f_h[2] == pytest.approx(fz_demo + 1000.0 * 0.05, abs=1e-9)
    above = op.step(t, np.array([0.45, 0.0, 0.33]), np.zeros(3))  # 3 cm past, upwards
    assert above.f_h[2] == pytest.approx(fz_demo - 1000.0 * 0.03, abs=1e-9)
    with pytest.raises(ConfigError, match="reach_m"):
        OperatorConfig(reach_m=0.0)


def test_approach_starts_at_grasp_and_ramps_smoothly(paper):
    op = ScriptedOperator(paper, PLAIN)
    x_grasp = np.array([0.40, 0.05, 0.2])
    dt = 1e-3
    ts = np.arange(0.0, 1.5, dt)
    f = []
    for k, t in enumerate(ts):
        out = op.step(t, x_grasp, np.zeros(3))  # handle held still at the grasp point
        if k == 0:
            np.testing.assert_allclose(out.x_hand[:2], x_grasp[:2], atol=1e-15)
            np.testing.assert_array_equal(out.f_h, np.zeros(3))
        f.append(out.f_h)
    f = np.array(f)
    # the force grows continuously from 0 (the hand's velocity, hence D ẋ_hand, starts at 0 too)
    assert np.max(np.abs(f[1])) < 0.05 and np.max(np.abs(f[:5])) < 0.2
    assert abs(f[1, 2]) < 1e-4  # z: w fz with a C1 weight, quadratic onset
    assert np.max(np.abs(np.diff(f, axis=0))) < 2.0  # N per ms, far below a step of ~60 N
    # after the approach: full spring-damper force towards the shape, full demonstrated fz
    t = ts[-1]
    target, rate = shape_xy(paper, 0, t)
    np.testing.assert_allclose(f[-1, :2], 600.0 * (target - x_grasp[:2]) + 40.0 * rate, atol=1e-9)
    assert f[-1, 2] == pytest.approx(paper.skills[0].fz.value(2.4 * t))
    # halfway through the approach the z force is exactly half the demonstrated one
    out = ScriptedOperator(paper, PLAIN)
    out.step(0.0, x_grasp, np.zeros(3))
    mid = out.step(0.5, x_grasp, np.zeros(3))
    assert mid.f_h[2] == pytest.approx(0.5 * paper.skills[0].fz.value(2.4 * 0.5))


def test_approach_hand_velocity_is_the_derivative_of_its_target(paper):
    op = ScriptedOperator(paper)
    x_grasp = np.array([0.40, 0.05, 0.0])
    op.step(0.0, x_grasp, np.zeros(3))
    h = 1e-6
    for t in (0.2, 0.5, 0.8):
        # with the handle at the hand's target and still, the force is D * hand velocity
        x_hand = op.step(t, x_grasp, np.zeros(3)).x_hand
        out = op.step(t, x_hand, np.zeros(3))
        xm = op.step(t - h, x_grasp, np.zeros(3)).x_hand
        xp = op.step(t + h, x_grasp, np.zeros(3)).x_hand
        np.testing.assert_allclose(out.f_h[:2] / 40.0, (xp - xm)[:2] / (2 * h), atol=1e-6)


def test_each_demo_regrasps_where_the_handle_is(paper):
    op = ScriptedOperator(paper)
    op.step(0.0, np.array([0.3, 0.0, 0.0]), np.zeros(3))
    t2 = paper.skills[1].t_start
    x_new = np.array([0.5, 0.07, 0.0])
    out = op.step(t2, x_new, np.zeros(3))
    assert out.skill == 1 and out.hands_on and out.theta == 0.0
    np.testing.assert_allclose(out.x_hand[:2], x_new[:2], atol=1e-15)
    np.testing.assert_array_equal(out.f_h, np.zeros(3))


def test_no_force_in_hands_off_and_after_the_end(paper):
    op = ScriptedOperator(paper)
    x, xd = np.array([0.4, 0.1, 0.05]), np.array([0.3, -0.2, 0.1])
    op.step(0.0, x, xd)
    s1 = paper.skills[0]
    for t in (s1.t_hands_off, s1.t_hands_off + 3.0, s1.t_end - 1e-6):
        out = op.step(t, x, xd)
        assert not out.hands_on and out.skill == 0
        np.testing.assert_array_equal(out.f_h, np.zeros(3))
        assert out.theta == pytest.approx(s1.omega * t)
    for t in (paper.duration_s, paper.duration_s + 10.0):
        out = op.step(t, x, xd)
        assert not out.hands_on and out.skill == -1
        np.testing.assert_array_equal(out.f_h, np.zeros(3))


def test_phase_is_omega_times_time_since_start(paper):
    op = ScriptedOperator(paper)
    for i, s in enumerate(paper.skills):
        for t in (s.t_start, s.t_start + 1.7, s.t_hands_off - 0.01):
            out = op.step(t, np.zeros(3), np.zeros(3))
            assert out.skill == i
            assert out.theta == pytest.approx(s.omega * (t - s.t_start), abs=1e-12)


def test_config_validation(paper):
    with pytest.raises(ConfigError, match=r"approach_s: must be a number >= 0 s, got -1.0"):
        OperatorConfig(approach_s=-1.0)
    with pytest.raises(ConfigError, match=r"z_damping: .* got nan"):
        OperatorConfig(z_damping=float("nan"))
    with pytest.raises(ConfigError, match=r"must not exceed skill\[0\] \(S1\) demo of 35 s"):
        ScriptedOperator(paper, OperatorConfig(approach_s=40.0))
    ScriptedOperator(paper, OperatorConfig(approach_s=0.0)).step(1.0, np.zeros(3), np.zeros(3))


def test_smoothstep_is_c1():
    assert smoothstep(-1.0) == (0.0, 0.0) and smoothstep(2.0) == (1.0, 0.0)
    assert smoothstep(0.5) == (0.5, 1.5)


def test_point_mass_follows_the_demonstrated_circle(paper):
    """A 3 kg mass pushed only by the hand in x-y traces S1's clockwise circle within a few mm."""
    op = ScriptedOperator(paper)
    mass_kg, dt = 3.0, 1e-3
    x = np.array([0.42, 0.03, 0.0])  # handle starts off the circle
    xd = np.zeros(3)
    s1 = paper.skills[0]
    t_stop = 4 * 2 * np.pi / s1.omega  # four periods
    errors, radii, angles, f_first = [], [], [], None
    for k in range(int(round(t_stop / dt))):
        t = k * dt
        out = op.step(t, x, xd)
        f_first = out.f_h if f_first is None else f_first
        xd[:2] += dt * out.f_h[:2] / mass_kg  # semi-implicit Euler
        x[:2] += dt * xd[:2]
        if t + dt > 2.0:  # approach (1 s) and the transient are over
            target, _ = shape_xy(paper, 0, t + dt)
            errors.append(np.linalg.norm(x[:2] - target))
            rel = x[:2] - np.array(paper.center)
            radii.append(np.linalg.norm(rel))
            angles.append(np.arctan2(rel[1], rel[0]))
    np.testing.assert_array_equal(f_first, np.zeros(3))
    # m ω² r / |K − m ω² + i ω D| ≈ 2.3 mm of lag: within a few mm
    assert max(errors) < 0.004
    assert abs(np.mean(radii) - 0.08) < 0.003
    turned = np.unwrap(angles)
    assert turned[-1] - turned[0] < -2 * np.pi  # more than a full turn, clockwise


def drawn_by_a_handle(omega, x_axis, cfg, stiffness=400.0, damping=25.0, mass=8.0, seconds=30.0):
    """A free 8 kg handle (the teacher's shaped mass) in the plane, moved by the operator's hand
    only; the RMS distance of its path from the shape over the last 3 periods."""
    scenario = parse_scenario(
        {
            "name": "one",
            "center": [0.0, 0.0],
            "operator": {"stiffness": stiffness, "damping": damping},
            "skill": [{"name": "A", "omega": omega, "demo": seconds, "hands_off": 1.0,
                       "x": x_axis, "y": {"sin": [0.05]}, "fz": {"mean": -5.0}}],
        },
        "test",
    )  # fmt: skip
    op = ScriptedOperator(scenario, cfg)
    x, v, dt = np.zeros(3), np.zeros(3), 1e-3
    err = []
    for k in range(int(seconds / dt)):
        t = k * dt
        f = op.step(t, x, v).f_h
        v[:2] += dt * f[:2] / mass  # semi-implicit Euler of the handle
        x[:2] += dt * v[:2]
        if t > seconds - 3 * 2 * np.pi / omega:
            target, _ = shape_xy(scenario, 0, t)
            err.append(np.linalg.norm(x[:2] - target))
    return float(np.sqrt(np.mean(np.square(err))))


@pytest.mark.parametrize(
    "omega, x_axis",
    [(2.4, {"cos": [0.08]}), (3.5, {"cos": [0.10]}), (2.5, {"sin": [0.0, 0.0, 0.04]})],
    ids=["circle at 2.4", "ellipse at 3.5", "1:3 figure (7.5 rad/s: above the hand's resonance)"],
)
def test_the_hand_corrects_until_the_handle_draws_the_shape(omega, x_axis):
    plain = drawn_by_a_handle(omega, x_axis, PLAIN)
    corrected = drawn_by_a_handle(omega, x_axis, OperatorConfig())
    assert plain > 0.004  # the hand's spring alone: the handle strays from the shape
    assert corrected < 0.05 * plain, (plain, corrected)
