"""The Pandas drawn with their meshes: each link's mesh from the URDF, placed by forward
kinematics in the dashboard's process.

A station sends its joint angles with each arm pose (7 numbers at the spatial rate); the
dashboard's process computes every link's placement with Pinocchio from the same URDF as the
simulation and the dynamics, and logs it as the ``Transform3D`` of an entity that holds that
link's mesh (``Asset3D``, static). The URDF's collision meshes are drawn: its visual ones are
COLLADA files, which Rerun does not read. The tool (the sponge, the handle) is drawn as its pad,
a box at the tool point, and the operator's hand as a ball tied to the handle by a line (the
hand's spring).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import rerun as rr

from common.dashboard_arrow import send_transforms
from common.panda import SPONGE_HALF_SIZE_M, panda_description_dir, panda_urdf_path

ARM_DOF = 7
# Light tints of the stations' colours, so the meshes read as Pandas and as which station.
MESH_TINT = {"student": (170, 200, 235), "teacher": (180, 225, 180)}
TOOL_COLOR = {"student": (240, 200, 60), "teacher": (70, 70, 70)}
HAND_COLOR = (230, 150, 120)
HAND_RADIUS_M = 0.035


class ArmMeshes:
    """The Panda's link meshes (names, files) and their placements for given joint angles."""

    def __init__(self) -> None:
        urdf = str(panda_urdf_path())
        self.model = pin.buildModelFromUrdf(urdf)
        share = panda_description_dir().parents[2]  # what the URDF's package:// paths start at
        geom = pin.buildGeomFromUrdf(
            self.model, urdf, pin.GeometryType.COLLISION, package_dirs=[str(share)]
        )
        objects = [o for o in geom.geometryObjects if o.meshPath.lower().endswith(".stl")]
        self.names = [o.name.rsplit("_", 1)[0] for o in objects]  # panda_link3_0 → panda_link3
        self.files = [Path(o.meshPath) for o in objects]
        self._joints = [o.parentJoint for o in objects]
        self._local = [o.placement.copy() for o in objects]
        self._hand = self.names.index("panda_hand")
        self._data = self.model.createData()
        self._q = pin.neutral(self.model)  # the arm's 7 joints, then the fingers (closed)

    def placements(self, q_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each mesh's translation (n, m, 3) and rotation (n, m, 3, 3) in the base frame, for
        ``n`` rows of joint angles (n, 7)."""
        n, m = len(q_rows), len(self.names)
        t, rot = np.empty((n, m, 3)), np.empty((n, m, 3, 3))
        model, data, q = self.model, self._data, self._q
        for i, q_arm in enumerate(q_rows):
            q[:ARM_DOF] = q_arm
            pin.forwardKinematics(model, data, q)
            for j, (joint, local) in enumerate(zip(self._joints, self._local, strict=True)):
                pose = data.oMi[joint] * local
                t[i, j], rot[i, j] = pose.translation, pose.rotation
        return t, rot

    def tool_boxes(self, rot: np.ndarray, tool_points: np.ndarray) -> np.ndarray:
        """The pad's centre (n, 3): half its thickness behind the tool point, along the
        flange's axis (``rot`` from :meth:`placements`)."""
        axis = rot[:, self._hand, :, 2]
        return tool_points - SPONGE_HALF_SIZE_M[2] * axis


MESH_BATCH_S = 0.5  # poses per mesh unit: a unit costs about as much for 3 poses as for 15


class MeshRows:
    """A :class:`~common.dashboard_logger.StationLogger`'s poses for the meshes (joint angles,
    the hand, NaN: not holding, the tool point), sealed every ``capacity`` poses into one unit:
    a unit's cost is nearly all per unit, so the meshes go in larger batches than the skeleton
    (they trail a live view by up to ``MESH_BATCH_S``). Makes the meshes (and logs them,
    static) when made."""

    def __init__(
        self, stream: rr.RecordingStream, root: str, role: str, capacity: int, tool: bool
    ) -> None:
        self.meshes = ArmMeshes()
        self.root, self.tool = root, tool
        log_static(stream, root, self.meshes, role, tool)
        self._times = np.zeros((2, capacity))  # sim, wall
        self._q = np.zeros((capacity, ARM_DOF))
        self._hand = np.full((capacity, 3), np.nan)
        self._tool_points = np.zeros((capacity, 3))
        self._hand_used = False
        self.n = 0

    def put(self, t_sim, t_wall, q, hand, tool_point) -> bool:
        """Buffer one pose (``tool_point`` in the base frame); whether the unit is full."""
        i = self.n
        self._times[:, i] = t_sim, t_wall
        self._q[i], self._tool_points[i] = q, tool_point
        self._hand[i] = np.nan if hand is None else hand
        self._hand_used |= hand is not None
        self.n = i + 1
        return self.n == len(self._q)

    def seal(self) -> tuple:
        """The buffered poses as a unit (sim times, wall times, the rest for :meth:`send`)."""
        n, self.n = self.n, 0
        hands = self._hand[:n].copy() if self._hand_used else None
        t_sim, t_wall = self._times[:, :n].copy()
        return t_sim, t_wall, (self._q[:n].copy(), self._tool_points[:n].copy(), hands)

    def send(self, stream, times, unit: tuple, offset: np.ndarray, schemas: dict) -> None:
        q, tool_points, hands = unit
        send_poses(
            stream, self.root, self.meshes, times, q, offset, tool_points, hands, self.tool,
            schemas,
        )  # fmt: skip


def log_static(
    stream: rr.RecordingStream, root: str, meshes: ArmMeshes, role: str, tool: bool = True
) -> None:
    """Each link's mesh under ``<root>/robot/<link>``, with ``tool`` the tool's pad under
    ``<root>/robot/tool`` (static; their transforms come with each pose), and the style of
    the operator's hand."""
    tint = MESH_TINT.get(role, (200, 200, 200))
    for name, path in zip(meshes.names, meshes.files, strict=True):
        stream.log(f"{root}/robot/{name}", rr.Asset3D(path=path, albedo_factor=tint), static=True)
    if tool:
        stream.log(
            f"{root}/robot/tool",
            rr.Boxes3D(
                half_sizes=[SPONGE_HALF_SIZE_M],
                colors=[TOOL_COLOR.get(role, (90, 90, 90))],
                fill_mode=rr.components.FillMode.Solid,
            ),
            static=True,
        )
    if role != "teacher":
        return
    stream.log(
        f"{root}/operator/hand",
        rr.Points3D.from_fields(colors=[HAND_COLOR], radii=HAND_RADIUS_M),
        static=True,
    )
    stream.log(
        f"{root}/operator/spring",
        rr.LineStrips3D.from_fields(colors=[HAND_COLOR], radii=0.004),
        static=True,
    )


def send_poses(
    stream: rr.RecordingStream,
    root: str,
    meshes: ArmMeshes,
    times: tuple[np.ndarray, np.ndarray],
    q_rows: np.ndarray,
    offset: np.ndarray,
    tool_points: np.ndarray,
    hands: np.ndarray | None,
    tool: bool = True,
    schemas: dict | None = None,
) -> None:
    """One batch of poses: every link's and the pad's transform (one record batch for all of
    them, all rows at once), the hand and its spring where it holds the handle (``hands``
    (n, 3), NaN rows: not holding). Positions in the base frame, drawn moved by ``offset``;
    ``times`` = (sim, wall) seconds of the rows; ``schemas`` caches the record batch's."""
    t, rot = meshes.placements(q_rows)
    t += offset
    entities = [f"{root}/robot/{name}" for name in meshes.names]
    if tool:  # the pad turns with the flange
        box = meshes.tool_boxes(rot, tool_points) + offset
        flange = meshes.names.index("panda_hand")
        t = np.concatenate((t, box[:, None]), axis=1)
        rot = np.concatenate((rot, rot[:, flange : flange + 1]), axis=1)
        entities.append(f"{root}/robot/tool")
    hand = None
    if hands is not None:
        held = ~np.isnan(hands[:, 0])
        pair = (hands[held] + offset, tool_points[held] + offset)
        hand = (f"{root}/operator/hand", f"{root}/operator/spring", *pair, held.astype(int))
    send_transforms(stream, {} if schemas is None else schemas, entities, *times, t, rot, hand)
