"""An independent model of a `robot_file` robot: Pinocchio's URDF parser on the same file.

Pinocchio builds the robot with a planar root joint (`JointModelPlanar`) and holds the same
joints drake_mm holds (`buildReducedModel` at their positions); drake_mm's base frame P sits
at X_P,root from the file's root link, so that offset is moved into the planar joint's subtree
here (placements of its child joints, frames and its body inertia). Only the description
loader's results (which file, which joints held where, X_P,root, the end-effector frame) and
the file's text as drake_mm prepares it (`arm_file.prepared_urdf_text`: collisions out, a
physically invalid inertia repaired) are taken from drake_mm; kinematics and dynamics are
Pinocchio's.

Pinocchio's planar joint has q = (x, y, cos φ, sin φ) and a velocity in the root's own frame,
v = (R(φ)ᵀ (ẋ, ẏ), φ̇), so drake_mm's quantities (q̇ = (ẋ, ẏ, φ̇, arm rates)) follow with
v = T(q) q̇: D = Tᵀ D_pin T, g = Tᵀ g_pin, J = J_pin T, and accelerations a = Ṫ q̇ + T q̈.
Used by tests/test_robot_file.py (D, J, g, Ḃη, m to 1e-10).
"""

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from drake_mm.description.file_text import locked_positions, prepared_urdf_text, read_mimics


class PinocchioRobotFile:
    """D, g, J (pose task: (v; ω) of the end effector in world), Ḃη and m of a differential-drive
    or omnidirectional `robot_file` robot, in drake_mm's coordinates q = (x, y, φ, arm...)."""

    def __init__(self, description):
        arm = description.arm_model
        if description.robot_file is None or arm is None:
            raise ValueError("expected a description with robot_file (loaded by drake_mm.load_description)")
        self.kind = description.base.kind
        # The file as drake_mm reads it (collisions out, invalid inertias repaired): the same robot.
        text, _, _ = prepared_urdf_text(Path(arm.path))
        full = pin.buildModelFromXML(text, pin.JointModelPlanar())
        locked = dict(arm.resolved_locked)
        # drake_mm holds <mimic> followers at offset + multiplier · (the leader's held position): so does the peer.
        locked.update({name: value for name, value in locked_positions(read_mimics(Path(arm.path)), locked).items()
                       if name not in locked})
        q_ref = pin.neutral(full)
        lock_ids = []
        for name, value in locked.items():
            jid = full.getJointId(name)
            joint = full.joints[jid]
            if joint.nq == 2:   # a continuous joint: (cos θ, sin θ)
                q_ref[joint.idx_q:joint.idx_q + 2] = [math.cos(value), math.sin(value)]
            else:
                q_ref[joint.idx_q] = value
            lock_ids.append(jid)
        model = pin.buildReducedModel(full, lock_ids, q_ref)
        self._move_root(model, arm.mount_pose.GetDeterministicValue())
        self.model, self.data = model, model.createData()
        self.ee = model.getFrameId(arm.end_effector_frame)
        names = [name for name, _ in arm.joints]
        self.n = 3 + len(names)
        if model.nv != self.n:
            raise AssertionError(f"Pinocchio has {model.nv} velocities, drake_mm {self.n} positions")
        # Positions/velocities of the arm joints (1-dof each) in Pinocchio's vectors, in drake_mm's order.
        self._iq = [(model.joints[model.getJointId(n)].idx_q, model.joints[model.getJointId(n)].nq) for n in names]
        self._iv = np.array([model.joints[model.getJointId(n)].idx_v for n in names], dtype=int)
        if self.kind == "differential_drive_wheels":
            rf = description.robot_file
            self.wheels = {"radius": description.base.wheel_radius, "track": description.base.axle_track,
                           "signs": rf.wheel_signs,
                           "index": [description.position_names.index(n) for n in rf.wheel_joints]}
        tool = np.asarray(description.task.end_effector_offset, float)
        if np.any(tool != 0.0):
            raise NotImplementedError("an end_effector_offset: the peer takes the end-effector frame as is")

    @staticmethod
    def _move_root(model, X_PR) -> None:
        """Puts the root body at X_PR in the planar joint's frame (drake_mm's mount pose)."""
        X = pin.SE3(np.array(X_PR.rotation().matrix()), np.array(X_PR.translation()))
        for j in range(2, model.njoints):
            if model.parents[j] == 1:
                model.jointPlacements[j] = X * model.jointPlacements[j]
        model.inertias[1] = model.inertias[1].se3Action(X)
        for frame in model.frames:
            if frame.parentJoint == 1 and frame.type != pin.FrameType.JOINT:
                frame.placement = X * frame.placement

    def _q(self, q):
        out = np.zeros(self.model.nq)
        out[:4] = [q[0], q[1], math.cos(q[2]), math.sin(q[2])]
        for (i, nq), angle in zip(self._iq, q[3:]):
            out[i:i + nq] = [math.cos(angle), math.sin(angle)] if nq == 2 else [angle]   # a continuous joint: nq 2
        return out

    def _T(self, q) -> np.ndarray:
        """v_pin = T q̇."""
        c, s = math.cos(q[2]), math.sin(q[2])
        T = np.zeros((self.n, self.n))
        T[0:2, 0:2] = [[c, s], [-s, c]]
        T[2, 2] = 1.0
        T[self._iv, np.arange(3, self.n)] = 1.0
        return T

    def _Tdot_qdot(self, q, qdot) -> np.ndarray:
        c, s, w = math.cos(q[2]), math.sin(q[2]), qdot[2]
        out = np.zeros(self.n)
        out[0:2] = w * np.array([[-s, c], [-c, -s]]) @ qdot[0:2]
        return out

    def configuration(self, q, eta):
        """(q̇, q̈) = (S η, Ṡ η) of the base kind, written out here (eq. 13)."""
        c, s = math.cos(q[2]), math.sin(q[2])
        if self.kind == "omnidirectional":
            return np.asarray(eta, float), np.zeros(self.n)
        if self.kind == "differential_drive_wheels":   # η = (θ̇_L, θ̇_R, the rest of q[3:] in order)
            r, b = self.wheels["radius"], self.wheels["track"]
            wl, wr = self.wheels["signs"][0] * eta[0], self.wheels["signs"][1] * eta[1]
            v, w = r * (wl + wr) / 2, r * (wr - wl) / b
            qdot = np.zeros(self.n)
            qdot[:3] = [c * v, s * v, w]
            qdot[self.wheels["index"]] = eta[:2]
            qdot[[i for i in range(3, self.n) if i not in self.wheels["index"]]] = eta[2:]
        else:
            v, w = eta[0], eta[1]
            qdot = np.concatenate([[c * v, s * v, w], eta[2:]])
        qddot = np.zeros(self.n)
        qddot[0:2] = [-s * w * v, c * w * v]
        return qdot, qddot

    def mass_matrix(self, q) -> np.ndarray:
        T = self._T(q)
        M = pin.crba(self.model, self.data, self._q(q))
        M = np.triu(M) + np.triu(M, 1).T   # crba fills the upper triangle
        return T.T @ M @ T

    def gravity(self, q) -> np.ndarray:
        return self._T(q).T @ pin.computeGeneralizedGravity(self.model, self.data, self._q(q))

    def task_jacobian(self, q) -> np.ndarray:
        J = pin.computeFrameJacobian(self.model, self.data, self._q(q), self.ee, pin.LOCAL_WORLD_ALIGNED)
        return J @ self._T(q)

    def task_pose(self, q) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[self.ee]

    def _motion(self, q, eta):
        qdot, qddot = self.configuration(q, eta)
        T = self._T(q)
        return self._q(q), T @ qdot, self._Tdot_qdot(q, qdot) + T @ qddot

    def posture_kinematics_bias(self, q, eta) -> np.ndarray:
        """Ḃη: the end effector's classical acceleration (linear; angular) in world with η̇ = 0."""
        qp, v, a = self._motion(q, eta)
        pin.forwardKinematics(self.model, self.data, qp, v, a)
        pin.updateFramePlacements(self.model, self.data)
        acc = pin.getFrameClassicalAcceleration(self.model, self.data, self.ee, pin.LOCAL_WORLD_ALIGNED)
        return np.concatenate([acc.linear, acc.angular])

    def reduced_bias(self, q, eta, S) -> np.ndarray:
        """m = Sᵀ(D Ṡη + C q̇ + g) through one RNEA pass at q̈ = Ṡη."""
        qp, v, a = self._motion(q, eta)
        return S.T @ (self._T(q).T @ pin.rnea(self.model, self.data, qp, v, a))
