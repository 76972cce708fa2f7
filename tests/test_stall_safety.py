"""A stalled controller never leaves the arm on a stale torque: after ``zoh_max_ms`` of missed
ticks the simulated Panda is braked (gravity compensated, joints damped) and comes to rest."""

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
    assert v_braked < 0.07 * v0  # ... the brake stopped it (0.036 v0 measured)
    assert travel_braked < 0.12 * travel_held  # 9 mm against 166 mm measured
    assert np.all(np.isfinite(braked.q))


def test_a_braked_arm_at_rest_stays_where_it_is():
    robot = Robot(PandaConfig(), SceneConfig(), PostureConfig(), (0.45, 0.0, 0.3))
    robot.sense()
    x0 = robot.x.copy()
    robot.coast(0, 1000)  # a whole second without commands, braked
    robot.sense()
    assert np.linalg.norm(robot.x - x0) < 1e-4  # gravity compensated: it does not sag away
