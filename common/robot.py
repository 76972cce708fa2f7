"""One simulated Panda with its dynamics and task-space torque law, as a station drives it.

Owns the MuJoCo simulation and the Pinocchio dynamics of the same URDF and the buffers they share,
so a station only deals in task-space forces: ``sense()``, ``command(f_task)``, ``step()``.
"""

from __future__ import annotations

import numpy as np

from common.dynamics import PandaDynamics
from common.jit import kernel
from common.linalg import spd_solve
from common.panda import PandaConfig
from common.sim import PandaSim, SceneConfig, with_tool
from common.task_control import R_TOOL_DOWN, PostureConfig, Torque, task_torque


class SensorNoise:
    """Gaussian noise of a 3-axis sensor, one sample a tick, drawn ``block`` samples at a time
    from ``rng`` (the same stream as one draw per tick)."""

    def __init__(self, std: float, rng: np.random.Generator, block: int = 1024) -> None:
        self.std, self.rng, self.block = std, rng, block
        self._rows = np.empty((0, 3))
        self._i = 0

    def sample(self) -> np.ndarray:
        if self._i == len(self._rows):
            self._rows = self.rng.normal(0.0, self.std, (self.block, 3))
            self._i = 0
        self._i += 1
        return self._rows[self._i - 1]


_NO_NOISE = np.zeros(3)


@kernel("void(f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[:, ::1])")
def _contact_force(J, tau_c, noise, out, JJt, b, w, L):
    """out = −[(J Jᵀ)⁻¹ J τ_c]_{0:3}: the tool's force on its environment from the contact
    torques (the wrench on the robot whose joint torques they are, reversed)."""
    for i in range(6):
        s = 0.0
        for k in range(7):
            s += J[i, k] * tau_c[k]
        b[i] = s
        for j in range(i, 6):
            s = 0.0
            for k in range(7):
                s += J[i, k] * J[j, k]
            JJt[i, j] = s
            JJt[j, i] = s
    spd_solve(JJt, b, w, L)
    for i in range(3):
        out[i] = noise[i] - w[i]


class Robot:
    """A torque-controlled Panda whose tool starts at ``start_xyz`` pointing down."""

    def __init__(
        self, panda: PandaConfig, scene: SceneConfig, posture: PostureConfig, start_xyz
    ) -> None:
        panda = with_tool(panda, scene)  # both models carry the scene's tool
        self.sim = PandaSim(panda, scene)
        self.dyn = PandaDynamics(panda)
        self.posture = posture
        start = np.asarray(start_xyz, dtype=float)
        q0 = self.dyn.inverse_kinematics(start, R_TOOL_DOWN, np.array(panda.q_nominal))
        reached, _ = self.dyn.tool_pose(q0)
        if np.linalg.norm(reached - start) > 1e-4:
            raise ValueError(f"start position {start.tolist()} is out of the Panda's reach")
        self.q_nominal = q0  # null-space posture target
        self.sim.reset(q0)
        self.q = np.zeros(7)
        self.dq = np.zeros(7)
        self.tau_contact = np.zeros(7)
        self.tau = np.zeros(7)
        self.saturated = False  # the last command was changed by a limit (see Torque)
        self.clamped = False  # a torque of the last command was clamped to its limit
        self._tool_force = np.zeros(3)
        self._JJt, self._L6 = np.zeros((6, 6)), np.zeros((6, 6))  # contact_force scratch
        self._b6, self._w6 = np.zeros(6), np.zeros(6)
        self.sense()
        self.tau[:] = self.dyn.g

    @property
    def dt(self) -> float:
        return self.sim.dt

    @property
    def x(self) -> np.ndarray:
        return self.dyn.x

    @property
    def xd(self) -> np.ndarray:
        return self.dyn.xd

    def sense(self) -> None:
        """Read joint state and contact torques, refresh the dynamics terms."""
        self.sim.read(self.q, self.dq, self.tau_contact)
        self.dyn.update(self.q, self.dq)

    def contact_force(self, noise: np.ndarray | None = None) -> np.ndarray:
        """Force the tool applies to its environment (N, base frame), estimated from the joint
        torques the contacts produce, as a Panda estimates it: f = −[(J Jᵀ)⁻¹ J τ_c]_{0:3},
        plus the sensor's ``noise`` (3,) if given."""
        out = np.empty(3)
        n = _NO_NOISE if noise is None else noise
        _contact_force(
            self.dyn.J, self.tau_contact, n, out, self._JJt, self._b6, self._w6, self._L6
        )
        return out

    def command(self, f_task: np.ndarray, moment: np.ndarray | None = None) -> Torque:
        """Set the joint torque that realises task force ``f_task`` (and a feed-forward
        ``moment`` on top of the orientation hold), applied at the next step."""
        out = task_torque(self.dyn, f_task, self.q_nominal, self.posture, moment, out=self.tau)
        self.saturated, self.clamped = out.saturated, out.clamped
        return out

    def apply_tool_force(self, f: np.ndarray) -> None:
        """An external force at the tool (the operator's hand), held until changed."""
        self._tool_force[:] = f
        self.sim.set_tool_force(self._tool_force)

    def step(self) -> None:
        self.sim.step(self.tau)

    def coast(self, n: int, braked: int = 0) -> None:
        """Advance ``n`` steps under the last command (zero-order hold), then ``braked`` steps
        with the arm braked: gravity and Coriolis compensated (MuJoCo's bias force of the step
        before), every joint held where the brakes engaged, critically damped on its own
        inertia, no task force. A braked arm has the external tool force (the operator's hand)
        taken off: its station does not step the hand through the stall, and its last force,
        held, would push the braked arm on; the station sets it again on its next tick."""
        for _ in range(n):
            self.sim.step(self.tau)
        if braked:
            self.apply_tool_force(np.zeros(3))
            q_brake = self.sim.data.qpos[:7].copy()
            w = self.posture.brake_omega_rad_s
            m = self.sim.joint_inertia()
            k, d = m * w * w, 2.0 * m * w
            for _ in range(braked):
                self.sim.brake_step(q_brake, k, d)
