"""The Panda model: MuJoCo and Pinocchio from one URDF agree; the task-space law does its job."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from common.dough import RollerConfig
from common.dynamics import PandaDynamics
from common.panda import TAU_MAX_NM, PandaConfig
from common.robot import Robot
from common.sim import PandaSim, SceneConfig, with_tool
from common.task_control import PostureConfig, limit_torque

TABLE_Z = SceneConfig().table_height_m


def random_configurations(dynamics, rng, n):
    lo, hi = dynamics.model.lowerPositionLimit, dynamics.model.upperPositionLimit
    return rng.uniform(lo, hi, size=(n, 7))


def test_mujoco_and_pinocchio_agree_on_tool_position_and_inertia(dynamics, panda_cfg, rng):
    sim = PandaSim(panda_cfg, SceneConfig())
    worst_pos, worst_M = 0.0, 0.0
    for q in random_configurations(dynamics, rng, 100):
        sim.reset(q)
        dynamics.update(q, np.zeros(7))
        worst_pos = max(worst_pos, np.abs(sim.tool_position() - dynamics.x).max())
        worst_M = max(worst_M, np.abs(sim.mass_matrix()[:7, :7] - dynamics.M).max())
    assert worst_pos < 1e-3  # the required bound; in fact they agree to rounding
    assert worst_pos < 1e-9
    assert worst_M < 1e-9  # same armature and the same sponge mass in both models


def test_mujoco_and_pinocchio_agree_with_the_rolling_pin(rng):
    scene = SceneConfig(table=True, roller=RollerConfig())
    panda = with_tool(PandaConfig(), scene)
    sim, dynamics = PandaSim(panda, scene), PandaDynamics(panda)
    assert sim.model.nv == 7  # the pin is welded: no tool joint
    worst_pos, worst_M = 0.0, 0.0
    for q in random_configurations(dynamics, rng, 50):
        sim.reset(q)
        dynamics.update(q, np.zeros(7))
        worst_pos = max(worst_pos, np.abs(sim.tool_position() - dynamics.x).max())
        worst_M = max(worst_M, np.abs(sim.mass_matrix() - dynamics.M).max())
    assert worst_pos < 1e-9  # the tool point on the pin's axis in both
    assert worst_M < 1e-9  # the pin's mass and inertia in both
    # and the pin's inertia is really there: M differs from the sponge's
    sponge = PandaDynamics(PandaConfig())
    sponge.update(q, np.zeros(7))
    assert np.abs(sponge.M - dynamics.M).max() > 1e-3


def test_task_inertia_is_symmetric_positive_definite(dynamics, rng):
    for q in random_configurations(dynamics, rng, 100):
        dynamics.update(q, rng.normal(0.0, 0.5, 7))
        L = dynamics.Lambda
        assert np.allclose(L, L.T, atol=1e-9 * np.abs(L).max())
        assert np.linalg.eigvalsh(0.5 * (L + L.T)).min() > 0.0
        assert np.allclose(dynamics.Lambda6, dynamics.Lambda6.T, atol=1e-6 * np.abs(L).max())


def test_dynamics_terms_match_independent_pinocchio_algorithms(dynamics, rng):
    model, data = dynamics.model, dynamics.model.createData()
    for q in random_configurations(dynamics, rng, 10):
        dq = rng.normal(0.0, 1.0, 7)
        dynamics.update(q, dq)
        assert np.allclose(dynamics.nle, pin.rnea(model, data, q, dq, np.zeros(7)), atol=1e-9)
        assert np.allclose(dynamics.g, pin.rnea(model, data, q, np.zeros(7), np.zeros(7)))
        assert np.allclose(dynamics.Minv @ dynamics.M, np.eye(7), atol=1e-8)
        # Jacobian against finite differences of the tool position
        eps = 1e-7
        x0, _ = dynamics.tool_pose(q)
        J_fd = np.column_stack(
            [(dynamics.tool_pose(q + eps * np.eye(7)[i])[0] - x0) / eps for i in range(7)]
        )
        assert np.allclose(dynamics.J[:3], J_fd, atol=1e-5)
        assert np.allclose(dynamics.xd, dynamics.J[:3] @ dq)


def make_robot(table: bool, start=(0.45, 0.0, 0.25)) -> Robot:
    return Robot(PandaConfig(), SceneConfig(table=table), PostureConfig(), start)


def run(robot: Robot, seconds: float, law) -> None:
    for _ in range(int(round(seconds / robot.dt))):
        robot.sense()
        robot.command(law(robot))
        robot.step()


def test_gravity_compensated_robot_holds_still_without_a_task_force():
    robot = make_robot(table=False)
    x0 = robot.x.copy()
    run(robot, 2.0, lambda r: np.zeros(3))
    assert np.linalg.norm(robot.x - x0) < 1e-3


def test_task_space_impedance_reaches_its_target_within_2mm():
    robot = make_robot(table=False)
    target = robot.x + np.array([0.05, -0.04, 0.03])
    K, D = 2000.0, 90.0
    run(robot, 3.0, lambda r: K * (target - r.x) - D * r.xd)
    assert np.linalg.norm(robot.x - target) < 2e-3
    assert np.linalg.norm(robot.xd) < 1e-3
    # orientation held by the rotational impedance: tool still pointing down
    assert robot.dyn.R[2, 2] < -0.999


@pytest.mark.parametrize("x_y", [(0.45, 0.0), (0.37, 0.06), (0.53, -0.06)])
def test_pressing_with_10N_feed_forward_gives_10N_on_the_table(x_y):
    robot = make_robot(table=True, start=(x_y[0], x_y[1], TABLE_Z + 0.01))
    xy = np.array(x_y)

    def law(r):
        f = np.zeros(3)
        f[:2] = 800.0 * (xy - r.x[:2]) - 60.0 * r.xd[:2]
        f[2] = -10.0 - 60.0 * r.xd[2]
        return f

    run(robot, 2.0, law)
    normal = robot.sim.contact_normal_force()  # ground truth from the contact solver
    estimate = robot.contact_force()  # from joint torques, as a Panda estimates it
    assert normal == pytest.approx(10.0, rel=0.10)
    assert -estimate[2] == pytest.approx(10.0, rel=0.10)
    assert np.abs(estimate[:2]).max() < 1.0


def test_sponge_is_a_soft_linear_spring_of_a_few_kN_per_m():
    robot = make_robot(table=True, start=(0.45, 0.0, TABLE_Z + 0.01))
    samples = []
    for force in (8.0, 16.0):
        run(robot, 1.5, lambda r, f=force: np.array([0.0, 0.0, -f]) - 60.0 * r.xd)
        samples.append((robot.sim.contact_normal_force(), TABLE_Z - robot.x[2]))
    (f1, p1), (f2, p2) = samples
    stiffness = (f2 - f1) / (p2 - p1)
    assert 1000.0 < stiffness < 5000.0
    assert stiffness == pytest.approx(SceneConfig().sponge_stiffness_n_m, rel=0.1)


def test_sliding_contact_force_is_smooth_not_chattering():
    """The sponge keeps contact while it slides a circle under a constant push."""
    robot = make_robot(table=True, start=(0.45, 0.0, TABLE_Z + 0.005))
    forces = []

    def law(r):
        t = r.sim.time
        c = np.array([0.45 + 0.06 * np.cos(2.4 * t) - 0.06, 0.06 * np.sin(2.4 * t)])
        v = 0.06 * 2.4 * np.array([-np.sin(2.4 * t), np.cos(2.4 * t)])
        f = np.zeros(3)
        f[:2] = 2000.0 * (c - r.x[:2]) + 100.0 * (v - r.xd[:2])
        f[2] = -12.0 - 60.0 * r.xd[2]
        forces.append(r.sim.contact_normal_force())
        return f

    run(robot, 4.0, law)
    late = np.array(forces[2000:])
    assert late.min() > 3.0  # never leaves the table
    assert abs(late.mean() - 12.0) < 1.5


def test_torque_and_velocity_limits_of_the_real_panda_are_enforced():
    cfg = PostureConfig()
    tau = np.array([200.0, -200.0, 50.0, 0.0, 40.0, -40.0, 1.0])
    out = limit_torque(tau, np.zeros(7), cfg)
    assert np.all(np.abs(out.tau) <= TAU_MAX_NM)
    assert out.saturated
    fast = np.array([2.15, 0, 0, 0, 0, 0, 0])  # joint 1 near its 2.175 rad/s limit
    braked = limit_torque(np.zeros(7), fast, cfg)
    assert braked.tau[0] < 0.0 and braked.saturated
    free = limit_torque(np.ones(7), np.zeros(7), cfg)
    assert np.array_equal(free.tau, np.ones(7)) and not free.saturated


def test_a_huge_task_force_never_exceeds_the_torque_limits():
    robot = make_robot(table=False)
    robot.sense()
    out = robot.command(np.array([5000.0, 0.0, -5000.0]))
    assert out.saturated
    assert np.all(np.abs(robot.tau) <= TAU_MAX_NM)


def test_start_pose_out_of_reach_is_refused():
    with pytest.raises(ValueError, match="out of the Panda's reach"):
        make_robot(table=False, start=(1.5, 0.0, 0.2))
