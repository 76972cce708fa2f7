"""MuJoCo simulation of one Panda (and, for the student, its table and sponge).

The only module that imports MuJoCo. The URDF is compiled through ``MjSpec`` with the fingers
welded closed, torque motors on the 7 arm joints, the same armature as :mod:`common.dynamics`, a
site at the tool face, and on request a table with a soft sponge contact.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import mujoco
import numpy as np

from common.jit import kernel
from common.panda import (
    ARM_JOINTS,
    FLANGE,
    SPONGE_HALF_SIZE_M,
    TAU_MAX_NM,
    TOOL_FRAME,
    PandaConfig,
    panda_description_dir,
    panda_urdf_path,
)

_TABLE_HALF_M = (0.35, 0.5, 0.02)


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


@dataclass(frozen=True)
class SceneConfig:
    """The world around one robot. ``table`` is False for the teacher (free space, a handle)."""

    timestep_s: float = 0.001
    table: bool = False
    table_height_m: float = 0.20  # height of the table top in the robot base frame
    table_x_m: float = 0.55  # centre of the table top (its edge stays clear of the base)
    sponge_stiffness_n_m: float = 2000.0  # the sponge pad's compression spring
    sponge_damping_n_s_m: float = 10.0
    sponge_travel_m: float = 0.03  # compression before it bottoms out
    # Pad-table contact: near-rigid (direct solref, impedance close to 1), so the compliance
    # felt at the tool is the sponge's spring.
    contact_solref: tuple[float, float] = (-1e5, -600.0)
    contact_solimp: tuple[float, ...] = (0.99, 0.99, 0.001, 0.5, 2.0)
    friction: float = 0.3  # Coulomb coefficient sponge-table (regularised, see PandaSim)
    friction_v_eps_m_s: float = 0.005  # below this sliding speed friction turns viscous

    def __post_init__(self) -> None:
        if not 0.0001 <= self.timestep_s <= 0.01:
            raise ValueError(f"timestep_s must be in [0.0001, 0.01] s, got {self.timestep_s}")
        if not 0.0 <= self.friction <= 2.0:
            raise ValueError(f"friction must be in [0, 2], got {self.friction}")
        if not 100.0 <= self.sponge_stiffness_n_m <= 1e5:
            raise ValueError(
                f"sponge_stiffness_n_m must be in [100, 1e5] N/m, got {self.sponge_stiffness_n_m}"
            )
        if not 0.0 <= self.sponge_damping_n_s_m <= 1e3:
            raise ValueError(
                f"sponge_damping_n_s_m must be in [0, 1000], got {self.sponge_damping_n_s_m}"
            )
        if not 0.001 <= self.sponge_travel_m <= 0.1:
            raise ValueError(
                f"sponge_travel_m must be in [0.001, 0.1] m, got {self.sponge_travel_m}"
            )


def _urdf_for_mujoco() -> str:
    mesh_dir = panda_description_dir() / "meshes" / "collision"
    compiler = (
        f'<mujoco><compiler meshdir="{mesh_dir}" strippath="true" discardvisual="true" '
        'fusestatic="false"/></mujoco>'
    )
    return re.sub(
        r"(<robot[^>]*>)", lambda m: m.group(1) + compiler, panda_urdf_path().read_text(), count=1
    )


def build_model(panda: PandaConfig, scene: SceneConfig) -> mujoco.MjModel:
    """Compile the robot (and scene) into a MuJoCo model."""
    spec = mujoco.MjSpec.from_string(_urdf_for_mujoco())
    for eq in list(spec.equalities):  # the finger <mimic> constraint
        spec.delete(eq)
    for joint in list(spec.joints):  # weld the fingers closed
        if joint.name not in ARM_JOINTS:
            spec.delete(joint)
    spec.option.timestep = scene.timestep_s
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # Robot links may touch the table but not each other (contype 1, conaffinity 0).
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 1, 0
    for name in ARM_JOINTS:
        joint = spec.joint(name)
        joint.armature = panda.armature_kg_m2
        joint.damping = [panda.joint_damping_nm_s, 0.0, 0.0]
        act = spec.add_actuator()
        act.name = name
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.ctrllimited = True
        i = ARM_JOINTS.index(name)
        act.ctrlrange = [-TAU_MAX_NM[i], TAU_MAX_NM[i]]
    flange = spec.body(FLANGE)
    site = flange.add_site()
    site.name = TOOL_FRAME
    site.pos = [0.0, 0.0, panda.tool_offset_m]
    # The sponge: a light pad on a slide joint along the tool axis, held by a spring-damper
    # (its compression is the sponge's), touching the table through a near-rigid contact.
    # MuJoCo's soft contacts are not springs under a sliding, force-controlled load (their
    # penetration follows the applied acceleration), so the compliance is a joint's.
    pad = flange.add_body()
    pad.name = "sponge"
    pad.pos = [0.0, 0.0, panda.tool_offset_m - SPONGE_HALF_SIZE_M[2]]
    pad.explicitinertial = True
    pad.mass = panda.sponge_mass_kg
    pad.ipos = [0.0, 0.0, 0.0]
    pad.inertia = [1e-5, 1e-5, 1e-5]
    slide = pad.add_joint()
    slide.name = "sponge"
    slide.type = mujoco.mjtJoint.mjJNT_SLIDE
    slide.axis = [0.0, 0.0, 1.0]  # along the tool: negative = compressed towards the flange
    slide.range = [-scene.sponge_travel_m, 0.0]
    slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    slide.stiffness = [scene.sponge_stiffness_n_m, 0.0, 0.0]
    slide.damping = [scene.sponge_damping_n_s_m, 0.0, 0.0]
    sponge = pad.add_geom()
    sponge.name = "sponge"
    sponge.type = mujoco.mjtGeom.mjGEOM_BOX
    sponge.size = list(SPONGE_HALF_SIZE_M)
    sponge.mass = 0.0
    sponge.margin = 0.002  # keeps the resting contact detected from step to step
    sponge.contype, sponge.conaffinity = 2, 2
    sponge.condim = 1  # frictionless in the solver: sliding friction is applied by PandaSim
    sponge.solref = list(scene.contact_solref)
    sponge.solimp = list(scene.contact_solimp)
    sponge.rgba = [0.95, 0.85, 0.2, 1.0]
    if scene.table:
        # The table: a box the robot's links collide with, and at its top surface a plane only
        # the sponge collides with (plane-box is analytic: a third of the cost of box-box).
        table = spec.worldbody.add_geom()
        table.name = "table"
        table.type = mujoco.mjtGeom.mjGEOM_BOX
        table.size = list(_TABLE_HALF_M)
        table.pos = [scene.table_x_m, 0.0, scene.table_height_m - _TABLE_HALF_M[2]]
        table.contype, table.conaffinity = 0, 1
        table.rgba = [0.6, 0.5, 0.4, 1.0]
        top = spec.worldbody.add_geom()
        top.name = "table_top"
        top.type = mujoco.mjtGeom.mjGEOM_PLANE
        top.size = [_TABLE_HALF_M[0], _TABLE_HALF_M[1], 0.01]
        top.pos = [scene.table_x_m, 0.0, scene.table_height_m]
        top.contype, top.conaffinity = 0, 2
        top.condim = 1
        top.rgba = [0.0, 0.0, 0.0, 0.0]
    return spec.compile()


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
        self._pad_body = self.model.body("sponge").id
        self._zero3 = np.zeros(3)
        self._qfrc_tool = np.zeros(self.model.nv)
        self._qfrc_friction = np.zeros(self.model.nv)
        self._vel6 = np.zeros(6)
        self._f_friction = np.zeros(3)
        self._pad_geom = self.model.geom("sponge").id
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
        self.data.qpos[:7] = q  # the sponge (dof 7) starts uncompressed
        mujoco.mj_forward(self.model, self.data)

    def read(self, q_out: np.ndarray, dq_out: np.ndarray, tau_contact_out: np.ndarray) -> None:
        """Copy joint positions, velocities and the joint torques the contacts (normal and
        friction) produce into caller buffers."""
        read_state(
            self._qpos,
            self._qvel,
            self._qfrc_constraint,
            self._qfrc_friction,
            q_out,
            dq_out,
            tau_contact_out,
        )

    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques (clamped by the motors' ranges) and advance one timestep."""
        self._friction()
        np.add(self._qfrc_tool, self._qfrc_friction, out=self._qfrc_applied)
        self._ctrl[:] = tau
        mujoco.mj_step(self.model, self.data)

    def brake_step(self, damping_nm_s_rad: float) -> None:
        """One step with the arm braked: τ = bias(q, q̇) − d q̇ (gravity and Coriolis
        compensated, every joint damped), as a robot whose commands stopped."""
        self._brake[:] = self._qfrc_bias[:7]
        self._brake -= damping_nm_s_rad * self._qvel[:7]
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
                self._qfrc_friction,
            )  # fmt: skip
        if on:
            mujoco.mj_applyFT(
                self.model,
                d,
                self._f_friction,
                self._zero3,
                self._point,
                self._pad_body,
                self._qfrc_friction,
            )
        elif self._friction_on:
            self._f_friction[:] = 0.0
            self._qfrc_friction[:] = 0.0
        self._friction_on = on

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
