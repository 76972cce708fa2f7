"""The MuJoCo model of one Panda and its world, built from the URDF with ``MjSpec``.

The fingers are welded closed, the 7 arm joints get torque motors and the same armature as
:mod:`common.dynamics`, a site marks the tool point; on request a table, and the tool: a sprung
sponge pad (the default) or a rolling pin (:mod:`common.dough`). With :mod:`common.sim`, the
only modules that import MuJoCo.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

import mujoco

from common.dough import RollerConfig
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
    roller: RollerConfig | None = None  # a rolling pin instead of the sponge (P2's dough)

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
    if scene.roller is None:
        _add_sponge(flange, panda, scene)
    else:
        _add_roller(flange, panda, scene)
    if scene.table:
        _add_table(spec, scene)
    return spec.compile()


def with_tool(panda: PandaConfig, scene: SceneConfig) -> PandaConfig:
    """``panda`` with the tool of ``scene``: a rolling pin puts the tool point on its axis and
    its mass and inertia on the flange (both models read them from here)."""
    r = scene.roller
    if r is None:
        return panda
    axis = 0.5 * r.mass_kg * r.radius_m**2
    across = r.mass_kg * (3.0 * r.radius_m**2 + r.length_m**2) / 12.0
    return dataclasses.replace(
        panda, tool_offset_m=r.offset_m, sponge_mass_kg=r.mass_kg, tool_com_m=0.0,
        tool_inertia_kg_m2=(axis, across, across),
    )  # fmt: skip


def _tool_body(flange, panda: PandaConfig, name: str):
    body = flange.add_body()
    body.name = name
    body.pos = [0.0, 0.0, panda.tool_offset_m + panda.tool_com_m]
    body.explicitinertial = True
    body.mass = panda.sponge_mass_kg
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = list(panda.tool_inertia_kg_m2)
    return body


def _contact_geom(body, scene: SceneConfig, name: str):
    geom = body.add_geom()
    geom.name = name
    geom.mass = 0.0
    geom.margin = 0.002  # keeps the resting contact detected from step to step
    geom.contype, geom.conaffinity = 2, 2  # the table top only
    geom.condim = 1  # frictionless in the solver: sliding friction is applied by PandaSim
    geom.solref = list(scene.contact_solref)
    geom.solimp = list(scene.contact_solimp)
    return geom


def _add_sponge(flange, panda: PandaConfig, scene: SceneConfig) -> None:
    """A light pad on a slide joint along the tool axis, held by a spring-damper (its
    compression is the sponge's), touching the table through a near-rigid contact. MuJoCo's
    soft contacts are not springs under a sliding, force-controlled load (their penetration
    follows the applied acceleration), so the compliance is a joint's."""
    pad = _tool_body(flange, panda, "sponge")
    slide = pad.add_joint()
    slide.name = "sponge"
    slide.type = mujoco.mjtJoint.mjJNT_SLIDE
    slide.axis = [0.0, 0.0, 1.0]  # along the tool: negative = compressed towards the flange
    slide.range = [-scene.sponge_travel_m, 0.0]
    slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    slide.stiffness = [scene.sponge_stiffness_n_m, 0.0, 0.0]
    slide.damping = [scene.sponge_damping_n_s_m, 0.0, 0.0]
    sponge = _contact_geom(pad, scene, "sponge")
    sponge.type = mujoco.mjtGeom.mjGEOM_BOX
    sponge.size = list(SPONGE_HALF_SIZE_M)
    sponge.rgba = [0.95, 0.85, 0.2, 1.0]


def _add_roller(flange, panda: PandaConfig, scene: SceneConfig) -> None:
    """A rolling pin welded to the flange, its axis along the flange's x (base x with the
    tool pointing down). It touches the table through a near-rigid, frictionless contact (it
    rolls); the dough is not a MuJoCo geom: its force is applied by ``PandaSim``."""
    r = scene.roller
    pin = _tool_body(flange, panda, "roller")
    geom = _contact_geom(pin, scene, "roller")
    geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    geom.size = [r.radius_m, 0.5 * r.length_m, 0.0]
    geom.quat = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]  # its z onto x
    geom.gap = geom.margin  # detected 2 mm early, pushing only from contact on
    geom.rgba = [0.75, 0.55, 0.35, 1.0]


def _add_table(spec, scene: SceneConfig) -> None:
    """A box the robot's links collide with, and at its top surface a plane only the tool
    collides with (plane-box is analytic: a third of the cost of box-box)."""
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
