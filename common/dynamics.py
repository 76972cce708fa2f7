"""Pinocchio dynamics of the Panda: kinematics, Jacobians, inertia, task-space terms (P1 (1), (3)).

The only module that imports Pinocchio. :class:`PandaDynamics` keeps the model apart from its
scratch data and fills preallocated arrays once per tick in :meth:`PandaDynamics.update`: two
Pinocchio calls (all terms, the tool frame) and one compiled kernel for the task-space terms.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from common.jit import kernel
from common.linalg import spd_inverse
from common.panda import (
    ARM_JOINTS,
    FINGER_JOINTS,
    FLANGE,
    TOOL_FRAME,
    PandaConfig,
    panda_urdf_path,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@kernel(
    "void(f8[:, :], f8[:, :], f8[:], f8[:, ::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1],"
    " f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1])"
)
def task_terms(
    M_upper, J, dq, Minv, xd, Lambda6, Lambda_inv, Lambda, Jbar_T, M, L7, JMinv, L6inv, L6, L3
):
    """M⁻¹ from the upper triangle of M (Pinocchio fills no more); ẋ = J_v q̇; Λ₆ =
    (J M⁻¹ Jᵀ)⁻¹, its translational mobility block Λ⁻¹ = J_v M⁻¹ J_vᵀ and Λ = (Λ⁻¹)⁻¹ (P1 §3.1);
    J̄ᵀ = Λ₆ J M⁻¹ for the null-space projector. ``M`` … ``L3`` are scratch."""
    for i in range(7):
        for j in range(i, 7):
            M[i, j] = M_upper[i, j]
            M[j, i] = M_upper[i, j]
    spd_inverse(M, Minv, L7)
    for i in range(3):
        s = 0.0
        for j in range(7):
            s += J[i, j] * dq[j]
        xd[i] = s
    for i in range(6):
        for j in range(7):
            s = 0.0
            for k in range(7):
                s += J[i, k] * Minv[k, j]
            JMinv[i, j] = s
    for i in range(6):
        for j in range(i, 6):
            s = 0.0
            for k in range(7):
                s += JMinv[i, k] * J[j, k]
            L6inv[i, j] = s
            L6inv[j, i] = s
    spd_inverse(L6inv, Lambda6, L6)
    for i in range(3):
        for j in range(3):
            Lambda_inv[i, j] = L6inv[i, j]
    spd_inverse(Lambda_inv, Lambda, L3)
    for i in range(6):
        for j in range(7):
            s = 0.0
            for k in range(6):
                s += Lambda6[i, k] * JMinv[k, j]
            Jbar_T[i, j] = s


@kernel(
    "void(f8[:], f8[:, :], f8[:], f8[:], f8[:, :], f8[:], f8[::1], f8[:, ::1], f8[::1], f8[::1],"
    " f8[:, ::1], f8[::1])"
)
def copy_terms(x_src, R_src, nle_src, g_src, J_src, a_src, x, R, nle, g, J, dJdq):
    """Pinocchio's results into the station's own arrays, in one call."""
    x[:] = x_src
    R[:, :] = R_src
    nle[:] = nle_src
    g[:] = g_src
    J[:, :] = J_src
    dJdq[:] = a_src


def build_pinocchio_model(cfg: PandaConfig) -> pin.Model:
    """The arm of the URDF with the fingers locked closed and a tool frame at the sponge face."""
    full = pin.buildModelFromUrdf(str(panda_urdf_path()))
    locked = [full.getJointId(name) for name in FINGER_JOINTS]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    names = [model.names[i] for i in range(1, model.njoints)]
    if tuple(names) != ARM_JOINTS:
        raise RuntimeError(f"unexpected joints in the Panda URDF: {names}")
    flange = model.getFrameId(FLANGE)
    parent = model.frames[flange].parentJoint
    placement = model.frames[flange].placement * pin.SE3(
        np.eye(3), np.array([0, 0, cfg.tool_offset_m])
    )
    model.addFrame(pin.Frame(TOOL_FRAME, parent, flange, placement, pin.FrameType.OP_FRAME))
    # The tool's mass, rigidly attached (a sponge pad at its rest position: its travel is a few
    # mm), its inertia given in the flange frame.
    placement = model.frames[flange].placement
    com = placement.act(np.array([0.0, 0.0, cfg.tool_offset_m + cfg.tool_com_m]))
    inertia = np.diag(cfg.tool_inertia_kg_m2)
    if len(set(cfg.tool_inertia_kg_m2)) > 1:  # (an isotropic inertia is the same in any frame)
        inertia = placement.rotation @ inertia @ placement.rotation.T
    model.inertias[parent] += pin.Inertia(cfg.sponge_mass_kg, com, inertia)
    model.armature[:] = cfg.armature_kg_m2
    return model


class PandaDynamics:
    """Everything the task-space controllers need at one joint state, refreshed by :meth:`update`.

    Attributes (valid after ``update``): ``x`` tool position (3,), ``R`` tool rotation (3, 3),
    ``J`` tool Jacobian (6, 7) in the world-aligned tool frame (linear rows first), ``M`` joint
    inertia (7, 7), ``Minv``, ``g`` gravity torque (7,), ``nle`` gravity + Coriolis/centrifugal
    torque (7,), ``Lambda`` translational task inertia (J M⁻¹ Jᵀ)⁻¹ (3, 3) and its inverse
    ``Lambda_inv`` (the mobility), ``Lambda6`` the same for the full 6-D task, ``Jbar_T`` =
    Λ₆ J M⁻¹ (6, 7) for the null-space projector, ``dJdq``
    classical tool acceleration at zero joint acceleration (6,).
    """

    def __init__(self, cfg: PandaConfig) -> None:
        self.cfg = cfg
        self.model = build_pinocchio_model(cfg)
        self.data = self.model.createData()
        self.frame_id = self.model.getFrameId(TOOL_FRAME)
        self.q = np.zeros(7)
        self.dq = np.zeros(7)
        self.x = np.zeros(3)
        self.R = np.eye(3)
        self.xd = np.zeros(3)
        self.J = np.zeros((6, 7))
        self.Minv = np.zeros((7, 7))
        self.g = np.zeros(7)
        self.nle = np.zeros(7)
        self.Lambda = np.zeros((3, 3))
        self.Lambda6 = np.zeros((6, 6))
        self.Lambda_inv = np.zeros((3, 3))
        self.Jbar_T = np.zeros((6, 7))
        self.dJdq = np.zeros(6)
        self._lower = np.tril_indices(7, -1)
        # views into Pinocchio's data (its buffers never move): read without a call each tick
        pin.computeAllTerms(self.model, self.data, self.q, self.dq)
        pin.updateFramePlacement(self.model, self.data, self.frame_id)
        pose = self.data.oMf[self.frame_id]
        self._translation, self._rotation = pose.translation, pose.rotation
        self._M, self._nle, self._g = self.data.M, self.data.nle, self.data.g
        self._scratch = (
            np.zeros((7, 7)),
            np.zeros((7, 7)),
            np.zeros((6, 7)),
            np.zeros((6, 6)),
            np.zeros((6, 6)),
            np.zeros((3, 3)),
        )

    def update(self, q: np.ndarray, dq: np.ndarray) -> PandaDynamics:
        """Recompute every term at (q, dq). Returns self for chaining."""
        model, data, fid = self.model, self.data, self.frame_id
        self.q[:] = q
        self.dq[:] = dq
        pin.computeAllTerms(model, data, self.q, self.dq)  # FK (a = 0), J, M, nle, g
        pin.updateFramePlacement(model, data, fid)
        copy_terms(
            self._translation,  # views into ``data``, refreshed by the calls above
            self._rotation,
            self._nle,
            self._g,
            pin.getFrameJacobian(model, data, fid, _LWA),
            pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector,
            self.x,
            self.R,
            self.nle,
            self.g,
            self.J,
            self.dJdq,
        )
        task_terms(
            self._M,
            self.J,
            self.dq,
            self.Minv,
            self.xd,
            self.Lambda6,
            self.Lambda_inv,
            self.Lambda,
            self.Jbar_T,
            *self._scratch,
        )
        return self

    @property
    def M(self) -> np.ndarray:
        """Joint inertia at the last update (Pinocchio fills its upper triangle only)."""
        M = np.array(self.data.M)
        M[self._lower] = M.T[self._lower]
        return M

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The joints' position limits (rad), lower and upper, from the URDF."""
        return self.model.lowerPositionLimit.copy(), self.model.upperPositionLimit.copy()

    def skeleton(self) -> np.ndarray:
        """The arm as points, base frame (m): its base, every joint's origin, the tool point,
        at the last :meth:`update` (for the dashboard's 3-D view)."""
        data = self.data
        points = [np.zeros(3)]
        points += [data.oMi[i].translation for i in range(1, self.model.njoints)]
        points.append(self.x)
        return np.array(points)

    def tool_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool position and rotation at ``q`` (kinematics only; ``update`` state untouched)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        pose = data.oMf[self.frame_id]
        return pose.translation.copy(), pose.rotation.copy()

    def inverse_kinematics(
        self, x_des: np.ndarray, R_des: np.ndarray, q_seed: np.ndarray, iters: int = 200
    ) -> np.ndarray:
        """Damped least-squares IK of the tool pose (setup only, never in the loop)."""
        model = self.model
        data = model.createData()
        q = np.array(q_seed, dtype=float)
        target = pin.SE3(np.asarray(R_des, dtype=float), np.asarray(x_des, dtype=float))
        for _ in range(iters):
            pin.framesForwardKinematics(model, data, q)
            current = data.oMf[self.frame_id]
            err = pin.log6(current.actInv(target)).vector
            if np.linalg.norm(err) < 1e-10:
                break
            J = pin.computeFrameJacobian(model, data, q, self.frame_id, pin.ReferenceFrame.LOCAL)
            q += J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
            q = np.clip(q, model.lowerPositionLimit, model.upperPositionLimit)
        return q
