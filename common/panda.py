"""The Franka Panda as both models see it: where its URDF lives, its limits, its tool.

One URDF (example-robot-data's ``panda_description``) is the single source of truth for the MuJoCo
simulation (:mod:`common.sim`) and the Pinocchio dynamics (:mod:`common.dynamics`).
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
FLANGE = "panda_hand"  # the body the tool (sponge or handle) is mounted on
TOOL_FRAME = "tool"
SPONGE_HALF_SIZE_M = (0.035, 0.035, 0.01)  # the pad box (half extents)
SPONGE_HALF_THICKNESS_M = SPONGE_HALF_SIZE_M[2]  # the tool point is at the pad's contact face

# Limits of the real Panda (Franka datasheet, also in the URDF).
TAU_MAX_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
DQ_MAX_RAD_S = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])


def panda_description_dir() -> Path:
    """The installed ``panda_description`` folder (no download: it ships in the wheel)."""
    dist = importlib.metadata.distribution("example-robot-data")
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    return path / "panda_description"


def panda_urdf_path() -> Path:
    return panda_description_dir() / "urdf" / "panda.urdf"


@dataclass(frozen=True)
class PandaConfig:
    """What both models must agree on beyond the URDF."""

    armature_kg_m2: float = 0.1  # reflected rotor inertia per joint (the URDF has none)
    joint_damping_nm_s: float = 0.05  # viscous joint friction, simulated only (unmodelled)
    tool_offset_m: float = 0.14  # tool contact face along the flange z axis, from panda_hand
    sponge_mass_kg: float = 0.05  # the tool pad (sponge on the student, handle on the teacher)
    # the tool's centre of mass along the tool axis from the tool point (the pad's centre is
    # half its thickness behind its face) and its principal inertia in the flange frame
    tool_com_m: float = -SPONGE_HALF_THICKNESS_M
    tool_inertia_kg_m2: tuple[float, float, float] = (1e-5, 1e-5, 1e-5)
    q_nominal: tuple[float, ...] = (0.0, 0.1, 0.0, -2.2, 0.0, 2.3, 0.785)  # posture seed

    def __post_init__(self) -> None:
        if not self.armature_kg_m2 >= 0.0:
            raise ValueError(f"armature_kg_m2 must be >= 0, got {self.armature_kg_m2}")
        if not self.joint_damping_nm_s >= 0.0:
            raise ValueError(f"joint_damping_nm_s must be >= 0, got {self.joint_damping_nm_s}")
        if not 0.0 <= self.tool_offset_m <= 0.3:
            raise ValueError(f"tool_offset_m must be in [0, 0.3] m, got {self.tool_offset_m}")
        if not 0.0 < self.sponge_mass_kg <= 1.0:
            raise ValueError(f"sponge_mass_kg must be in (0, 1] kg, got {self.sponge_mass_kg}")
        if not -0.1 <= self.tool_com_m <= 0.1:
            raise ValueError(f"tool_com_m must be in [-0.1, 0.1] m, got {self.tool_com_m}")
        if len(self.tool_inertia_kg_m2) != 3 or not all(
            0.0 < i <= 0.1 for i in self.tool_inertia_kg_m2
        ):
            raise ValueError(
                "tool_inertia_kg_m2 must be three values in (0, 0.1] kg m², "
                f"got {self.tool_inertia_kg_m2}"
            )
        if len(self.q_nominal) != 7:
            raise ValueError(f"q_nominal needs 7 joint angles, got {len(self.q_nominal)}")
