"""Safety of one arm: the inertia shaper never pumps energy into a free arm, the reflexes of
common.safety bring an arm that crosses a limit to a compliant hold, and the released-handle
brake. Physical outcomes, read off the simulated arm."""

from __future__ import annotations

import numpy as np
import pytest

from common.panda import PandaConfig
from common.robot import Robot
from common.safety import LIMITS, ReleaseBrake, ReleaseConfig, Safety, SafetyConfig
from common.sim import SceneConfig
from common.task_control import InertiaShaper, PostureConfig, ShapingConfig

PUSH_TICKS = 100


def free_arm(start, table=False):
    return Robot(PandaConfig(), SceneConfig(table=table), PostureConfig(), start)


def push_and_coast(start, v0, seconds=4.0):
    """A free arm pushed to ``v0`` for 0.1 s, then left alone with only its shaper on; the
    speed at the end of the push and the largest speed after it."""
    robot = free_arm(start)
    shaper = InertiaShaper(ShapingConfig(), robot.dt, robot.xd)
    v_push, v_max = 0.0, 0.0
    for k in range(int(seconds * 1000)):
        robot.sense()
        u = 150.0 * (v0 - robot.xd) if k < PUSH_TICKS else np.zeros(3)
        robot.command(u + shaper.step(robot.dyn, robot.xd))
        robot.step()
        speed = float(np.linalg.norm(robot.xd))
        if k == PUSH_TICKS:
            v_push = speed
        elif k > PUSH_TICKS:
            v_max = max(v_max, speed)
    return v_push, v_max


# the pose and push at which the shaper modelled on Λ₆'s block went unstable (0.15 m/s grew to
# 0.9 m/s within 2.5 s), then pushes drawn across the workspace
CASES = [((0.53, 0.03, 0.203), (0.1, -0.1, 0.05))]
_rng = np.random.default_rng(7)
for _start in [(0.45, 0.0, 0.22), (0.6, 0.15, 0.3), (0.35, -0.2, 0.2)]:
    _d = _rng.normal(size=3)
    CASES.append((_start, tuple(0.2 * _d / np.linalg.norm(_d))))


@pytest.mark.parametrize("start, v0", CASES)
def test_a_pushed_free_arm_never_speeds_up_under_its_inertia_shaping(start, v0):
    v_push, v_max = push_and_coast(start, np.array(v0))
    assert v_push > 0.1
    # nothing but the shaper acts after the push: it may change the apparent mass (so the
    # speed), never feed the arm energy (on Λ₆'s block the speed grew six-fold)
    assert v_max < 1.3 * v_push, (v_push, v_max)


def test_the_shaper_still_decouples_the_arm():
    """Pushed along x at the workspace centre, the unshaped arm also rises along z (the x-z
    coupling of its inertia, 0.37 m of z per m of x over 0.3 s); shaped, half as much."""

    def z_per_x(shaping):
        robot = free_arm((0.45, 0.0, 0.22))
        shaper = InertiaShaper(shaping, robot.dt, robot.xd)
        x0 = robot.x.copy()
        for _ in range(300):
            robot.sense()
            robot.command(np.array([10.0, 0.0, 0.0]) + shaper.step(robot.dyn, robot.xd))
            robot.step()
        robot.sense()
        d = robot.x - x0
        return d[2] / d[0]

    own, shaped = z_per_x(ShapingConfig(mass_kg=None)), z_per_x(ShapingConfig())
    assert own > 0.2
    assert abs(shaped) < 0.6 * own, (own, shaped)


def drive(robot, safety, force, seconds, t0=0.0):
    """Push the arm with a constant task force through its safety layer; its positions."""
    xs = []
    for k in range(int(seconds * 1000)):
        robot.sense()
        f = robot.contact_force()
        safety.step(t0 + k * robot.dt, robot.dt, robot.x, robot.xd, f, robot.q, robot.dq,
                    robot.clamped)  # fmt: skip
        robot.command(safety.blend(np.array(force, dtype=float), robot.x, robot.xd))
        robot.step()
        xs.append(robot.x.copy())
    return np.array(xs)


def test_an_arm_pushed_out_of_its_workspace_is_held_at_the_box():
    start = (0.45, 0.0, 0.22)
    robot = free_arm(start)
    safety = Safety(SafetyConfig(), start, *robot.dyn.joint_limits)
    xs = drive(robot, safety, [25.0, 0.0, 0.0], 3.0)
    summary = safety.summary()
    assert summary["workspace"]["count"] >= 1
    assert summary["workspace"]["t_s"] > 0.1
    # without the layer 25 N for 3 s carries an 8-12 kg arm metres; held, it stops at the box
    # and comes back inside; the command that kept pushing is tried again after each hold
    assert xs[:, 0].max() < start[0] + 0.25 + 0.08
    assert summary["workspace"]["count"] <= 3


def test_a_fast_arm_is_braked_to_rest_inside_its_hold():
    start = (0.45, 0.0, 0.22)
    robot = free_arm(start)
    cfg = SafetyConfig(speed_max_m_s=0.3)
    safety = Safety(cfg, start, *robot.dyn.joint_limits)
    xs = drive(robot, safety, [0.0, 30.0, 0.0], 0.6)
    assert safety.counts["speed"] >= 1
    speeds = np.linalg.norm(np.diff(xs, axis=0), axis=1) / robot.dt
    assert speeds.max() < 2.0 * cfg.speed_max_m_s
    drive(robot, safety, [0.0, 0.0, 0.0], 1.0, t0=0.6)  # the push is over
    assert float(np.linalg.norm(robot.xd)) < 0.02


def test_pressing_past_the_force_limit_lets_the_contact_go():
    start = (0.45, 0.0, 0.205)
    robot = free_arm(start, table=True)
    # the press limit and the descent limit would stop it first: off for this test
    cfg = SafetyConfig(force_max_n=40.0, press_max_n=100.0, descent_max_m_s=1.0)
    safety = Safety(cfg, start, *robot.dyn.joint_limits)
    drive(robot, safety, [0.0, 0.0, -90.0], 1.0)
    assert safety.counts["force"] >= 1
    robot.sense()
    # while held the press is gone: the arm rests on the table with far less than the limit
    assert float(np.linalg.norm(robot.contact_force())) < 20.0


def sensed_normal_force(press_n, table_gap_m, seconds, cfg):
    """Largest sensed normal force of an arm pushed down with ``press_n`` from
    ``table_gap_m`` above the table, through the safety layer."""
    start = (0.45, 0.0, 0.20 + table_gap_m)
    robot = free_arm(start, table=True)
    safety = Safety(cfg, start, *robot.dyn.joint_limits)
    f_max = 0.0
    for k in range(int(seconds * 1000)):
        robot.sense()
        f = robot.contact_force()
        f_max = max(f_max, abs(float(f[2])))
        safety.step(k * robot.dt, robot.dt, robot.x, robot.xd, f, robot.q, robot.dq,
                    robot.clamped)  # fmt: skip
        robot.command(safety.blend(np.array([0.0, 0.0, -press_n]), robot.x, robot.xd))
        robot.step()
    return f_max, safety


def test_a_controller_cannot_press_the_tool_into_the_table_past_the_press_limit():
    cfg = SafetyConfig()
    f_max, safety = sensed_normal_force(150.0, 0.003, 1.0, cfg)
    assert f_max < 1.2 * cfg.press_max_n, f_max  # 150 N asked; the sponge bottoms at 55-60 N
    off, _ = sensed_normal_force(150.0, 0.003, 1.0, SafetyConfig(enabled=False))
    assert off > 2.0 * cfg.press_max_n  # what the same command does without the layer


def test_an_arm_falling_towards_the_table_is_stopped_before_it_hits_it():
    # 40 N down from 8 cm above: it reaches 0.6 m/s, bottoms the sponge out (> 200 N) unheld
    cfg = SafetyConfig()
    f_max, safety = sensed_normal_force(40.0, 0.08, 1.5, cfg)
    assert safety.counts["descent"] >= 1  # held; let go to the same fall, held again
    assert f_max < 5.0, f_max  # held above the table: it never touches it
    off, _ = sensed_normal_force(40.0, 0.08, 1.5, SafetyConfig(enabled=False))
    assert off > 100.0, off


def test_a_crossing_is_counted_once_and_the_command_comes_back_after_the_hold():
    cfg = SafetyConfig(hold_s=0.2, resume_s=0.1)
    safety = Safety(cfg, (0.0, 0.0, 0.0), -np.ones(7), np.ones(7))
    zero, q = np.zeros(3), np.zeros(7)
    outside = np.array([0.3, 0.0, 0.0])
    dt = 0.001
    for k in range(50):  # 50 ticks outside: one crossing
        assert safety.step(k * dt, dt, outside, zero, zero, q, q, False) == (
            ["workspace"] if k == 0 else []
        )
    assert safety.counts["workspace"] == 1 and safety.weight == 1.0
    np.testing.assert_allclose(safety.x_hold, [0.24, 0.0, 0.0])
    weights = []
    for k in range(400):
        safety.step(0.05 + k * dt, dt, zero, zero, zero, q, q, False)
        weights.append(safety.weight)
    weights = np.array(weights)
    assert np.all(weights[:195] == 1.0)  # held for hold_s
    assert weights[-1] == 0.0 and np.all(np.diff(weights) <= 0.0)
    assert 0.09 < np.count_nonzero((weights > 0.0) & (weights < 1.0)) * dt < 0.11
    u = np.array([5.0, 5.0, 5.0])
    np.testing.assert_array_equal(safety.blend(u.copy(), zero, zero), u)


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("speed", {"xd": [2.0, 0.0, 0.0]}),
        ("descent", {"xd": [0.0, 0.0, -0.3]}),
        ("force", {"f": [0.0, 0.0, -90.0]}),
        ("joint_position", {"q": [0.0, 0.0, 0.0, 0.995, 0.0, 0.0, 0.0]}),
        ("joint_velocity", {"dq": [0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0]}),
        ("torque", {"clamped": True}),
        ("workspace", {"x": [np.nan, 0.0, 0.0]}),
    ],
)
def test_each_limit_is_named_with_its_first_time(name, kwargs):
    safety = Safety(SafetyConfig(), (0.0, 0.0, 0.0), -np.ones(7), np.ones(7))
    state = {"x": np.zeros(3), "xd": np.zeros(3), "f": np.zeros(3), "q": np.zeros(7),
             "dq": np.zeros(7), "clamped": False}  # fmt: skip
    state.update({k: np.array(v, dtype=float) if k != "clamped" else v for k, v in kwargs.items()})
    assert safety.step(1.5, 0.001, **state) == [name]
    summary = safety.summary()
    assert summary[name] == {"count": 1, "t_s": 1.5}
    assert all(summary[other]["count"] == 0 for other in LIMITS if other != name)
    assert np.all(np.isfinite(safety.x_hold))
    assert safety.weight == (0.0 if name == "torque" else 1.0)  # a clamp holds nothing


def test_disabled_safety_never_holds():
    safety = Safety(SafetyConfig(enabled=False), (0.0, 0.0, 0.0), -np.ones(7), np.ones(7))
    far = np.array([5.0, 0.0, 0.0])
    assert safety.step(0.0, 0.001, far, far, far, np.zeros(7), np.zeros(7), True) == []
    assert safety.weight == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"box_lo_m": (0.1, -0.2, -0.1)},
        {"box_hi_m": (0.2, 0.2)},
        {"speed_max_m_s": 3.0},
        {"force_max_n": 0.0},
        {"hold_s": 0.0},
    ],
)
def test_bad_safety_settings_are_refused_by_name(kwargs):
    with pytest.raises(ValueError, match="safety."):
        SafetyConfig(**kwargs)


def test_the_release_brake_engages_only_after_the_hand_has_let_go():
    brake = ReleaseBrake(ReleaseConfig())
    dt = 0.001
    held = np.array([0.0, 0.0, -6.0])
    assert all(brake.step(held, 0.0, dt) == 0.0 for _ in range(500))
    d = [brake.step(np.zeros(3), 0.0, dt) for _ in range(200)]
    assert d[40] == 0.0  # not before 50 ms
    assert d[-1] == ReleaseConfig().damping_n_s_m
    assert brake.releases == 1
    assert brake.step(np.zeros(3), 1.0, dt) == 0.0  # the student leads: the handle follows it
    assert brake.step(held, 0.0, dt) == 0.0  # grabbed again: free at once


def test_a_student_held_by_its_safety_layer_learns_nothing_from_the_hold(paper):
    """Held by its safety layer mid-demonstration, the student's learner stands still: the held
    motion is not a demonstration."""
    from student_station.config import StudentConfig
    from tests.test_teleop_inproc import Pair, only_s1

    pair = Pair(only_s1(paper), StudentConfig())
    pair.run(3.0)  # coupled and learning
    learner = pair.student.reference.learner
    w_before = learner.rls.W.copy()
    pair.run(0.2)
    assert not np.array_equal(learner.rls.W, w_before)  # it was learning
    safety = pair.student.safety
    zero3, zero7 = np.zeros(3), np.zeros(7)
    safety.step(3.2, 0.001, np.array([9.0, 0.0, 0.2]), zero3, zero3, zero7, zero7, False)
    w_held = learner.rls.W.copy()
    pair.run(0.5)  # held from the next tick on (the box is far behind it)
    assert safety.weight == 1.0
    np.testing.assert_array_equal(learner.rls.W, w_held)
