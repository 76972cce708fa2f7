"""The student's arm with a rolling pin: robot, sensor, rolling control and safety, per tick.

Wires the pure :class:`~student_station.rolling.controller.RollingController` to a simulated
Panda whose tool is a rolling pin: sense the joint torques' contact force (plus the sensor's
noise), filter it, control, pass the command through the arm's reflexes, step the world. The
dough lives in the world only: the controller sees the sensed force and the kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from common.dough import Dough, DoughConfig, RollerConfig
from common.panda import PandaConfig
from common.robot import Robot, SensorNoise
from common.safety import Safety, SafetyConfig
from common.sim import SceneConfig
from common.task_control import PostureConfig, inertial_wrench
from student_station.rolling.controller import RollingControlConfig, RollingController


@dataclass(frozen=True)
class RollingArmConfig:
    """A rolling student's arm: its control, its tool, its world and its reflexes."""

    control: RollingControlConfig = field(default_factory=RollingControlConfig)
    roller: RollerConfig = field(default_factory=RollerConfig)
    panda: PandaConfig = field(default_factory=PandaConfig)
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(table=True))
    posture: PostureConfig = field(default_factory=PostureConfig)
    # the collision threshold well above rolling's forces (≤ 10 N pressing, a stuck pin's
    # 6-10 N of resistance) and the Panda's own reflexes' order of magnitude
    safety: SafetyConfig = field(default_factory=lambda: SafetyConfig(force_max_n=40.0))
    force_noise_n: float = 0.4  # the sensor's noise (std per axis)
    seed: int = 0
    # P2 (14)'s k_t: the reference's acceleration through the arm's task inertia, while rolling
    feedforward: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.force_noise_n <= 20.0:
            raise ValueError(f"force_noise_n must be in [0, 20] N, got {self.force_noise_n}")


class RollingArm:
    """The pin's arm over a table at ``center`` (x, y); ``start`` places its tool at ``above``."""

    def __init__(self, cfg: RollingArmConfig, center: tuple[float, float], above) -> None:
        self.cfg = cfg
        self.scene = replace(cfg.scene, table=True, roller=cfg.roller)
        self.robot = Robot(cfg.panda, self.scene, cfg.posture, above)
        self.dt = self.robot.dt
        self.table_z = self.scene.table_height_m
        self.center = (float(center[0]), float(center[1]))
        self.noise = SensorNoise(cfg.force_noise_n, np.random.default_rng(cfg.seed))
        self.control = RollingController(cfg.control)
        self.control.hold(self.robot.x)
        centre = (self.center[0], self.center[1], self.table_z + 0.05)
        self.safety = Safety(cfg.safety, centre, *self.robot.dyn.joint_limits)
        self.dough: Dough | None = None
        self.f_raw = np.zeros(3)  # the sensed contact force of the last tick (N)
        self.f_true = np.zeros(3)  # the same without the sensor's noise (for the metrics)
        self.u_task = np.zeros(3)  # the task force commanded (after the reflexes), N
        self._xdd = np.zeros(3)
        self.crossings: list[str] = []

    def place(self, dough_cfg: DoughConfig | None) -> Dough | None:
        """Put a fresh piece of dough on the table at the centre (None clears it)."""
        self.dough = None
        if dough_cfg is not None:
            self.dough = Dough(dough_cfg, self.cfg.roller, self.center, self.table_z)
        self.robot.sim.place_dough(self.dough)
        return self.dough

    def start(self, t: float, above) -> None:
        """Begin a phase: the controller hovers at ``above`` (3,)."""
        self.control.start(t, np.asarray(above, dtype=float))

    def tick(self, t: float, x_d, xd_d, xdd_d, f_d) -> None:
        """One control period at time ``t`` with the stroke reference (position, velocity,
        acceleration, force; read while rolling)."""
        robot, ctl = self.robot, self.control
        robot.sense()
        noise = self.noise.sample()
        self.f_raw[:] = robot.contact_force(noise)
        np.subtract(self.f_raw, noise, out=self.f_true)
        ctl.sense(self.f_raw, self.dt)
        u = ctl.step(t, self.dt, robot.x, robot.xd, x_d, xd_d, f_d).copy()
        moment = None
        if self.cfg.feedforward and ctl.rolling:
            self._xdd[:2] = ctl.beta * np.asarray(xdd_d)[:2]  # on the position axes
            w = inertial_wrench(robot.dyn, self._xdd)
            u += w[:3]
            moment = w[3:]
        crossed = self.safety.step(
            t, self.dt, robot.x, robot.xd, ctl.kf.f, robot.q, robot.dq, robot.clamped
        )
        self.crossings.extend(crossed)
        if self.safety.weight > 0.0:
            moment = None if moment is None else (1.0 - self.safety.weight) * moment
        self.u_task[:] = self.safety.blend(u, robot.x, robot.xd)
        robot.command(self.u_task, moment)
        robot.step()
