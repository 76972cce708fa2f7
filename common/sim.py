"""MuJoCo simulation of one Panda (and, for the student, its table and sponge).

The only module that imports MuJoCo. The URDF is compiled through ``MjSpec`` with the fingers
welded closed, torque motors on the 7 arm joints, the same armature as :mod:`common.dynamics`, a
site at the tool face, and on request a table with a soft sponge contact (SPEC §2).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import mujoco
import numpy as np

from common.panda import (
    ARM_JOINTS,
    FLANGE,
    TAU_MAX_NM,
    TOOL_FRAME,
    PandaConfig,
    panda_description_dir,
    panda_urdf_path,
)

_SPONGE_HALF_M = (0.035, 0.035, 0.015)
_TABLE_HALF_M = (0.35, 0.5, 0.02)


@dataclass(frozen=True)
class SceneConfig:
    """The world around one robot. ``table`` is False for the teacher (free space, a handle)."""

    timestep_s: float = 0.001
    table: bool = False
    table_height_m: float = 0.20  # height of the table top in the robot base frame
    table_x_m: float = 0.55  # centre of the table top (its edge stays clear of the base)
    # MuJoCo direct (negative) solref: stiffness and damping of the sponge contact. With the
    # constant solimp below the normal force is linear in penetration: about 1.9 kN/m at the
    # tool in the workspace (measured in tests/test_robot_model.py).
    sponge_solref: tuple[float, float] = (-15.0, -3.0)
    sponge_solimp: tuple[float, ...] = (0.5, 0.5, 0.001, 0.5, 2.0)
    friction: float = 0.3  # sliding friction coefficient sponge-table

    def __post_init__(self) -> None:
        if not 0.0001 <= self.timestep_s <= 0.01:
            raise ValueError(f"timestep_s must be in [0.0001, 0.01] s, got {self.timestep_s}")
        if not 0.0 <= self.friction <= 2.0:
            raise ValueError(f"friction must be in [0, 2], got {self.friction}")
        if not (self.sponge_solref[0] < 0 and self.sponge_solref[1] < 0):
            raise ValueError(f"sponge_solref must be (-stiffness, -damping), got {self.sponge_solref}")


def _urdf_for_mujoco() -> str:
    mesh_dir = panda_description_dir() / "meshes" / "collision"
    compiler = (
        f'<mujoco><compiler meshdir="{mesh_dir}" strippath="true" discardvisual="true" '
        'fusestatic="false"/></mujoco>'
    )
    return re.sub(r"(<robot[^>]*>)", lambda m: m.group(1) + compiler, panda_urdf_path().read_text(), 1)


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
    sponge = flange.add_geom()
    sponge.name = "sponge"
    sponge.type = mujoco.mjtGeom.mjGEOM_BOX
    sponge.size = list(_SPONGE_HALF_M)
    sponge.pos = [0.0, 0.0, panda.tool_offset_m - _SPONGE_HALF_M[2]]
    sponge.mass = 0.0  # the flange keeps its URDF inertia, so Pinocchio's model stays exact
    sponge.contype, sponge.conaffinity = 2, 2
    sponge.friction = [scene.friction, 0.005, 0.0001]
    sponge.solref = list(scene.sponge_solref)
    sponge.solimp = list(scene.sponge_solimp)
    sponge.rgba = [0.95, 0.85, 0.2, 1.0]
    if scene.table:
        table = spec.worldbody.add_geom()
        table.name = "table"
        table.type = mujoco.mjtGeom.mjGEOM_BOX
        table.size = list(_TABLE_HALF_M)
        table.pos = [scene.table_x_m, 0.0, scene.table_height_m - _TABLE_HALF_M[2]]
        table.contype, table.conaffinity = 1, 3
        table.friction = [scene.friction, 0.005, 0.0001]
        table.rgba = [0.6, 0.5, 0.4, 1.0]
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
        self.tau_applied = np.zeros(7)

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:7] = q
        mujoco.mj_forward(self.model, self.data)

    def q(self) -> np.ndarray:
        return self.data.qpos[:7].copy()

    def dq(self) -> np.ndarray:
        return self.data.qvel[:7].copy()

    def read(self, q_out: np.ndarray, dq_out: np.ndarray, tau_contact_out: np.ndarray) -> None:
        """Copy joint positions, velocities and the contact joint torques into caller buffers."""
        q_out[:] = self.data.qpos[:7]
        dq_out[:] = self.data.qvel[:7]
        tau_contact_out[:] = self.data.qfrc_constraint[:7]

    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques (clamped by the motors' ranges) and advance one timestep."""
        self.data.ctrl[:] = tau
        mujoco.mj_step(self.model, self.data)
        self.tau_applied[:] = self.data.actuator_force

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
