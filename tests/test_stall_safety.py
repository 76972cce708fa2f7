"""A stalled controller never leaves the arm on a stale torque: after ``zoh_max_ms`` of missed
ticks the simulated Panda is braked (gravity compensated, its joints held where they stopped)
and comes to rest where it is."""

from __future__ import annotations

import numpy as np

from common.panda import PandaConfig
from common.robot import Robot
from common.sim import SceneConfig
from common.task_control import PostureConfig


def pushed_robot() -> Robot:
    """A free-space Panda pushed along x by its controller for 0.2 s: moving when it stalls."""
    robot = Robot(PandaConfig(), SceneConfig(), PostureConfig(), (0.45, 0.0, 0.3))
    for _ in range(200):
        robot.sense()
        robot.command(np.array([15.0, 0.0, 0.0]))
        robot.step()
    robot.sense()
    return robot


def test_a_stall_longer_than_the_hold_brakes_the_arm_to_rest():
    held, braked = pushed_robot(), pushed_robot()
    x0, v0 = braked.x.copy(), float(np.linalg.norm(braked.xd))
    assert v0 > 0.1  # moving at the stall
    held.coast(300)  # 0.3 s under the last (pushing) torque
    braked.coast(5, 295)  # 5 ms of it, then braked
    held.sense()
    braked.sense()
    v_held, v_braked = np.linalg.norm(held.xd), np.linalg.norm(braked.xd)
    travel_held = np.linalg.norm(held.x - x0)
    travel_braked = np.linalg.norm(braked.x - x0)
    assert v_held > v0  # the stale push kept accelerating the arm ...
    assert v_braked < 0.01 * v0  # ... the brake stopped it (1e-7 v0 measured)
    assert travel_braked < 0.02 * travel_held  # 1.3 mm against 166 mm measured
    assert np.all(np.isfinite(braked.q))


def test_a_braked_arm_at_rest_stays_where_it_is():
    robot = Robot(PandaConfig(), SceneConfig(), PostureConfig(), (0.45, 0.0, 0.3))
    robot.sense()
    x0 = robot.x.copy()
    robot.coast(0, 1000)  # a whole second without commands, braked
    robot.sense()
    assert np.linalg.norm(robot.x - x0) < 1e-4  # gravity compensated: it does not sag away


def pressing_robot(press_n: float) -> Robot:
    """A Panda on the table pressing its sponge down with ``press_n`` for 1 s: at rest, in
    contact, its sponge compressed by about press / stiffness."""
    robot = Robot(PandaConfig(), SceneConfig(table=True), PostureConfig(), (0.45, 0.0, 0.22))
    for _ in range(1000):
        robot.sense()
        robot.command(np.array([0.0, 0.0, -press_n]))
        robot.step()
    robot.sense()
    return robot


def test_a_braked_arm_pressing_its_tool_keeps_its_contact():
    # the brakes hold the joints where they engaged: the compressed sponge neither lifts the
    # tool off the table (a joint-damped arm rises 20 mm, past the sponge's whole
    # compression, and lets go of the contact) nor lets it sink
    robot = pressing_robot(18.0)
    z0, f0 = float(robot.x[2]), float(robot.contact_force()[2])
    assert f0 < -15.0  # pressing
    robot.coast(0, 300)  # a 0.3 s stall, braked
    robot.sense()
    rise = float(robot.x[2]) - z0
    f1 = float(robot.contact_force()[2])
    assert abs(rise) < 1.2e-3, rise  # 0.6 mm measured
    assert f1 < 0.86 * f0, (f0, f1)  # still pressing: 7% of its force lost, measured
