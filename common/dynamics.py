"""Pinocchio dynamics of the Panda: kinematics, Jacobians, inertia, task-space terms (P1 (1), (3)).

The only module that imports Pinocchio. :class:`PandaDynamics` keeps the model apart from its
scratch data and fills preallocated arrays once per tick in :meth:`PandaDynamics.update`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from common.panda import (
    ARM_JOINTS,
    FINGER_JOINTS,
    FLANGE,
    SPONGE_HALF_THICKNESS_M,
    TOOL_FRAME,
    PandaConfig,
    panda_urdf_path,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# numpy's inverse kernel without its per-call checks (1.5 µs instead of 5 µs on 6×6); the
# matrices inverted here are task inertias, symmetric positive definite away from singularities.
_inv = np.linalg._umath_linalg.inv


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
    # The tool pad's mass, rigidly attached at its rest position (its travel is a few mm).
    pad_in_flange = np.array([0.0, 0.0, cfg.tool_offset_m - SPONGE_HALF_THICKNESS_M])
    pad_in_joint = model.frames[flange].placement.act(pad_in_flange)
    model.inertias[parent] += pin.Inertia(cfg.sponge_mass_kg, pad_in_joint, 1e-5 * np.eye(3))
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

    def update(self, q: np.ndarray, dq: np.ndarray) -> PandaDynamics:
        """Recompute every term at (q, dq). Returns self for chaining."""
        model, data = self.model, self.data
        self.q[:] = q
        self.dq[:] = dq
        pin.computeAllTerms(model, data, self.q, self.dq)  # FK (a = 0), J, M, nle, g
        pin.updateFramePlacement(model, data, self.frame_id)
        pose = data.oMf[self.frame_id]
        self.x[:] = pose.translation
        self.R[:] = pose.rotation
        self.J[:] = pin.getFrameJacobian(model, data, self.frame_id, _LWA)
        self.dJdq[:] = pin.getFrameClassicalAcceleration(model, data, self.frame_id, _LWA).vector
        self.xd[:] = self.J[:3] @ self.dq
        self.Minv[:] = pin.computeMinverse(model, data, self.q)
        self.Minv[self._lower] = self.Minv.T[self._lower]
        self.nle[:] = data.nle
        self.g[:] = data.g
        JMinv = self.J @ self.Minv
        Lambda6_inv = JMinv @ self.J.T
        self.Lambda6[:] = _inv(Lambda6_inv, signature="d->d")
        self.Lambda_inv[:] = Lambda6_inv[:3, :3]  # translational mobility J_v M⁻¹ J_vᵀ
        self.Lambda[:] = _inv(self.Lambda_inv, signature="d->d")
        self.Jbar_T[:] = self.Lambda6 @ JMinv  # transpose of the dynamically consistent inverse
        return self

    @property
    def M(self) -> np.ndarray:
        """Joint inertia at the last update (Pinocchio fills its upper triangle only)."""
        M = np.array(self.data.M)
        M[self._lower] = M.T[self._lower]
        return M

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
