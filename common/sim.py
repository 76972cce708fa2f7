"""MuJoCo simulation of one Panda (and, for the student, its table and its tool).

``PandaSim`` steps the model :mod:`common.sim_model` builds, and applies the contact forces the
solver does not produce: the sponge pad's sliding friction, or the dough's force on the rolling
pin (:mod:`common.dough`). With :mod:`common.sim_model`, the only modules that import MuJoCo.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from common.dough import Dough
from common.jit import kernel
from common.panda import ARM_JOINTS, FLANGE, TOOL_FRAME, PandaConfig
from common.sim_model import SceneConfig, build_model, with_tool

__all__ = ["PandaSim", "SceneConfig", "build_model", "with_tool"]


@kernel("b1(i4[:, :], i4[:], f8[:], f8[:, :], i8, f8[::1], f8, f8, f8[::1], f8[::1], f8[::1])")
def pad_friction(geom, efc_address, efc_force, pos, pad_geom, vel6, mu, eps2, point, f, qfrc):
    """Regularised Coulomb friction of the pad, f_t = −μ N v_t/√(v_t² + ε²), into ``f``, at
    ``point`` (the contacts' force-weighted mean position), ``qfrc`` zeroed for it; N is the
    total normal force of the contacts of geom ``pad_geom``, ``vel6`` the pad's velocity
    (angular, linear). False (nothing written) when the pad presses on nothing."""
    total = 0.0
    px = py = pz = 0.0
    for i in range(geom.shape[0]):
        if geom[i, 0] == pad_geom or geom[i, 1] == pad_geom:
            n = efc_force[efc_address[i]]
            total += n
            px += n * pos[i, 0]
            py += n * pos[i, 1]
            pz += n * pos[i, 2]
    if not total > 0.0:
        return False
    point[0], point[1], point[2] = px / total, py / total, pz / total
    vx, vy = vel6[3], vel6[4]
    scale = -mu * total / math.sqrt(vx * vx + vy * vy + eps2)
    f[0], f[1], f[2] = scale * vx, scale * vy, 0.0
    qfrc[:] = 0.0
    return True


@kernel("void(f8[:], f8[:], f8[:], f8[:], f8[::1], f8[::1], f8[::1])")
def read_state(qpos, qvel, qfrc_constraint, qfrc_friction, q_out, dq_out, tau_c_out):
    """Joint positions, velocities and the contacts' joint torques (normal and friction)."""
    for j in range(q_out.shape[0]):
        q_out[j] = qpos[j]
        dq_out[j] = qvel[j]
        tau_c_out[j] = qfrc_constraint[j] + qfrc_friction[j]


class PandaSim:
    """One simulated Panda, torque-controlled at the model timestep."""

    def __init__(self, panda: PandaConfig, scene: SceneConfig) -> None:
        self.panda = panda
        self.scene = scene
        self.model = build_model(panda, scene)
        self.data = mujoco.MjData(self.model)
        self._site = self.model.site(TOOL_FRAME).id
        self._dofs = np.array([self.model.joint(n).dofadr[0] for n in ARM_JOINTS])
        if not np.array_equal(self._dofs, np.arange(7)):
            raise RuntimeError(f"arm joints are not the first 7 dofs: {self._dofs}")
        self._flange_body = self.model.body(FLANGE).id
        tool = "sponge" if scene.roller is None else "roller"
        self._pad_body = self.model.body(tool).id
        self._zero3 = np.zeros(3)
        self._qfrc_tool = np.zeros(self.model.nv)
        # the contact forces PandaSim applies itself: the pad's friction or the dough's force
        self._qfrc_contact = np.zeros(self.model.nv)
        self._vel6 = np.zeros(6)
        self._f_friction = np.zeros(3)
        self._pad_geom = self.model.geom(tool).id
        self.dough: Dough | None = None
        self._eps2 = scene.friction_v_eps_m_s**2
        self._point = np.zeros(3)
        self._friction_on = False
        # views into MjData's fixed-size buffers (they never move; the efc_* arrays do)
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._qfrc_applied, self._qfrc_constraint = d.qfrc_applied, d.qfrc_constraint
        self._qfrc_bias = d.qfrc_bias
        self._brake = np.zeros(7)

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:7] = q  # the sponge (dof 7, if any) starts uncompressed
        mujoco.mj_forward(self.model, self.data)

    def read(self, q_out: np.ndarray, dq_out: np.ndarray, tau_contact_out: np.ndarray) -> None:
        """Copy joint positions, velocities and the joint torques the contacts (normal and
        friction) produce into caller buffers."""
        read_state(
            self._qpos,
            self._qvel,
            self._qfrc_constraint,
            self._qfrc_contact,
            q_out,
            dq_out,
            tau_contact_out,
        )

    def place_dough(self, dough: Dough | None) -> None:
        """Put a piece of dough under the rolling pin (None takes it away)."""
        if dough is not None and self.scene.roller is None:
            raise ValueError("dough needs a rolling pin: set scene.roller")
        self.dough = dough
        self._qfrc_contact[:] = 0.0

    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques (clamped by the motors' ranges) and advance one timestep."""
        if self.dough is not None:
            self._dough()
        elif self.scene.roller is None:
            self._friction()
        np.add(self._qfrc_tool, self._qfrc_contact, out=self._qfrc_applied)
        self._ctrl[:] = tau
        mujoco.mj_step(self.model, self.data)

    def joint_inertia(self) -> np.ndarray:
        """The arm joints' own inertia, the diagonal of the joint-space mass matrix M(q) (with
        the armature) of the last step (kg m²)."""
        m = self.model  # M is stored row by row (CSR), each row's diagonal element last
        return self.data.M[m.M_rowadr[:7] + m.M_rownnz[:7] - 1].copy()

    def brake_step(self, q_brake: np.ndarray, k_nm_rad: np.ndarray, d_nm_s_rad: np.ndarray) -> None:
        """One step with the arm braked: τ = bias(q, q̇) + k (q_b − q) − d q̇ (gravity and
        Coriolis compensated, every joint held at ``q_brake`` and damped; ``k`` and ``d`` per
        joint), as a robot whose commands stopped."""
        self._brake[:] = self._qfrc_bias[:7]
        self._brake += k_nm_rad * (q_brake - self._qpos[:7])
        self._brake -= d_nm_s_rad * self._qvel[:7]
        self.step(self._brake)

    def _friction(self) -> None:
        """Regularised Coulomb friction of the sponge on the table, f_t = −μ N v_t/√(v_t² + ε²),
        from the normal forces of the last step. (MuJoCo's own friction cone makes a light,
        sprung pad chatter in and out of contact while it slides.)"""
        d = self.data
        on = False
        if d.ncon > 0 and self.scene.friction != 0.0:
            con = d.contact
            mujoco.mj_objectVelocity(
                self.model, d, mujoco.mjtObj.mjOBJ_BODY, self._pad_body, self._vel6, 0
            )
            on = pad_friction(
                con.geom, con.efc_address, d.efc_force, con.pos, self._pad_geom, self._vel6,
                self.scene.friction, self._eps2, self._point, self._f_friction,
                self._qfrc_contact,
            )  # fmt: skip
        if on:
            mujoco.mj_applyFT(
                self.model,
                d,
                self._f_friction,
                self._zero3,
                self._point,
                self._pad_body,
                self._qfrc_contact,
            )
        elif self._friction_on:
            self._f_friction[:] = 0.0
            self._qfrc_contact[:] = 0.0
        self._friction_on = on

    def _dough(self) -> None:
        """The dough's force on the pin, from the pin's axis position and velocity at the
        start of this step, applied through the axis."""
        d = self.data
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_SITE, self._site, self._vel6, 0)
        dough = self.dough
        dough.step_into(d.site_xpos[self._site], self._vel6[3:], self.dt)
        self._qfrc_contact[:] = 0.0
        mujoco.mj_applyFT(
            self.model, d, dough.force, self._zero3, dough.point, self._flange_body,
            self._qfrc_contact,
        )  # fmt: skip

    def set_tool_force(self, f: np.ndarray) -> None:
        """Apply force ``f`` (3,) at the tool point (the operator's hand), held until changed."""
        self._qfrc_tool[:] = 0.0
        mujoco.mj_applyFT(
            self.model,
            self.data,
            np.asarray(f, dtype=float),
            self._zero3,
            self.data.site_xpos[self._site],
            self._flange_body,
            self._qfrc_tool,
        )

    def tool_position(self) -> np.ndarray:
        return self.data.site_xpos[self._site].copy()

    def contact_normal_force(self) -> float:
        """Sum of normal forces of the sponge's active contacts (N, ground truth for tests)."""
        total = 0.0
        force = np.zeros(6)
        for i in range(self.data.ncon):
            mujoco.mj_contactForce(self.model, self.data, i, force)
            total += force[0]
        return total

    def mass_matrix(self) -> np.ndarray:
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M[:7, :7]
