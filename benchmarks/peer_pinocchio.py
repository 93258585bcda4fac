"""A peer implementation of drake_mm's closed loop: Pinocchio + scipy.integrate.solve_ivp.

This is the loop a user of the paper would write without drake_mm, for the
benchmark to compare like with like. It computes the same mathematics as the
"reduced" formulation of `drake_mm.station.formulations` (ReducedOrderPlant + inverse
dynamics, eq. 9 + resolved-acceleration control, eq. 10-11):

    reference   r_d(t): the scenario's line (start = f(q0) unless given), r̈_d = 0
    RAC         w = r̈_d + K1 (ṙ_d − Bη) + K0 e − Ḃη,  a = B# w + N z
    ID          τ = (SᵀS)⁻¹ (m + M a)
    plant       q̇ = S η,  η̇ = M⁻¹ (SᵀS τ − m)

with M = SᵀDS, m = Sᵀ(D Ṡη + C(q, Sη) Sη + g) and D, Cq̇ + g, f, J, J̇q̇ from
Pinocchio on a fixed-base chain built from the DH rows (the paper's literal
prismatic-prismatic-revolute base + arm). Only drake_mm's description loader,
its DH helpers and `wrap_angle` are reused; no Drake system is involved.

Supported: differential-drive and omnidirectional bases, task kinds
planar_posture and position, the line reference, null-space objectives
none and posture.
"""

import math
import time

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from drake_mm.model.loader import load_description
from drake_mm.model.dh import joint_frames
from drake_mm.kernels.task import wrap_angle
from drake_mm.model.plant_builder import tool_frame, world_from_frame0


def _se3(X) -> pin.SE3:
    """A Drake RigidTransform as a Pinocchio SE3."""
    return pin.SE3(np.array(X.rotation().matrix()), np.array(X.translation()))


def _link_inertia(link) -> pin.Inertia:
    """Spatial inertia about the body (DH) frame, as plant_builder._spatial_inertia."""
    if link is None:
        return pin.Inertia.Zero()
    com = np.asarray(link.center_of_mass, float)
    if link.box is not None:
        lx, ly, lz = link.box
        I_c = link.mass / 12.0 * np.diag([ly ** 2 + lz ** 2, lx ** 2 + lz ** 2, lx ** 2 + ly ** 2])
    else:
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = link.inertia
        I_c = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]], float)
    return pin.Inertia(float(link.mass), com, I_c)


def build_pinocchio_model(description):
    """A fixed-base Pinocchio chain, one joint per DH row.

    Joint i sits at X_{body i-1, J_i} = X_JC(i-1) · X_PJ(i) from the previous joint
    frame (world → frame {0} for the first row); body i (DH frame {i}) is at X_JC(i)
    from its joint frame and carries the description's link inertia (zero if none).

    Returns:
        (model, frame id of the end effector).
    """
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    parent_id, body_frame = 0, 0   # the universe joint and its frame
    X_prev_child = _se3(world_from_frame0(description))   # the previous body frame, from its joint
    for row in description.joints:
        X_PJ, X_JC = joint_frames(description.dh_convention, row.alpha, row.a, row.theta, row.d)
        joint_model = pin.JointModelRZ() if row.type == "revolute" else pin.JointModelPZ()
        joint_id = model.addJoint(parent_id, joint_model, X_prev_child * _se3(X_PJ), row.name)
        X_JC = _se3(X_JC)
        model.appendBodyToJoint(joint_id, _link_inertia(description.link_for(row.name)), X_JC)
        joint_frame = model.addJointFrame(joint_id, body_frame)
        body_frame = model.addBodyFrame(f"link_{row.name}", joint_id, X_JC, joint_frame)
        parent_id, X_prev_child = joint_id, X_JC
    X_E = X_prev_child * _se3(tool_frame(description.task.end_effector_offset))
    ee = model.addFrame(pin.Frame("end_effector", parent_id, body_frame, X_E, pin.FrameType.OP_FRAME))
    return model, ee


class PinocchioClosedLoop:
    """The paper's closed loop on Pinocchio; state x = (q, η)."""

    def __init__(self, description, scenario):
        if isinstance(description, str):
            description = load_description(description)
        self.description = description
        self.scenario = scenario
        self.model, self.ee = build_pinocchio_model(description)
        self.data = self.model.createData()
        self.n = n = description.num_positions
        self.base_kind = description.base.kind
        if self.base_kind not in ("differential_drive", "omnidirectional"):
            raise NotImplementedError(f"base kind {self.base_kind!r}")
        self.m = n - 1 if self.base_kind == "differential_drive" else n
        self.task_kind = description.task.kind

        self.q0 = np.zeros(n) if scenario.initial_positions is None else np.asarray(scenario.initial_positions, float)
        self.eta0 = (np.zeros(self.m) if scenario.initial_velocities is None
                     else np.asarray(scenario.initial_velocities, float))

        if self.task_kind == "planar_posture":
            # ψ_e = ψ0 + Σ s_i q_i (exact for vertical revolute axes), as PlantModel._planar_yaw_model.
            pin.framesForwardKinematics(self.model, self.data, np.zeros(n))
            self.yaw_signs = np.zeros(n)
            self.yaw_signs[2] = 1.0
            for i in range(3, n):
                if description.joints[i].type == "revolute":
                    axis = self.data.oMi[i + 1].rotation[:, 2]
                    if abs(abs(axis[2]) - 1.0) > 1e-9:
                        raise ValueError("planar_posture needs vertical revolute arm axes")
                    self.yaw_signs[i] = np.sign(axis[2])
            R = self.data.oMf[self.ee].rotation
            self.yaw_offset = math.atan2(R[1, 0], R[0, 0])

        c = scenario.controller
        self.K0 = np.asarray(c.K0, float)
        self.K1 = np.asarray(c.K1, float)
        self.dls_threshold = c.damped_least_squares.threshold
        self.dls_max_damping = c.damped_least_squares.max_damping
        self.null_objective = c.null_space.objective
        if self.null_objective not in ("none", "posture"):
            raise NotImplementedError(f"null-space objective {self.null_objective!r}")
        self.null_gain = c.null_space.gain
        self.null_damping = c.null_space.damping
        pref = c.null_space.preferred_arm_positions
        self.preferred = self.q0[3:].copy() if pref is None else np.asarray(pref, float)

        ref = scenario.reference
        if ref.kind != "line":
            raise NotImplementedError(f"reference kind {ref.kind!r}")
        self.ref_start = self.task_pose(self.q0) if ref.start is None else np.asarray(ref.start, float)
        self.ref_goal = np.asarray(ref.goal, float)
        self.ref_t0 = float(ref.start_time)
        self.ref_T = float(ref.duration)
        self.ref_rate = (self.ref_goal - self.ref_start) / self.ref_T

    # --- wheel constraint ----------------------------------------------------
    def S(self, q):
        if self.base_kind == "omnidirectional":
            return np.eye(self.n)
        S = np.zeros((self.n, self.n - 1))
        S[0, 0], S[1, 0] = math.cos(q[2]), math.sin(q[2])
        S[2:, 1:] = np.eye(self.n - 2)
        return S

    def Sdot_eta(self, q, eta):
        out = np.zeros(self.n)
        if self.base_kind == "differential_drive":
            out[0] = -math.sin(q[2]) * eta[1] * eta[0]
            out[1] = math.cos(q[2]) * eta[1] * eta[0]
        return out

    # --- task ----------------------------------------------------------------
    def _task(self, q, p_WE):
        if self.task_kind == "planar_posture":
            return np.array([p_WE[0], p_WE[1], self.yaw_offset + self.yaw_signs @ q])
        return np.array(p_WE)

    def task_pose(self, q):
        pin.framesForwardKinematics(self.model, self.data, q)
        return self._task(q, self.data.oMf[self.ee].translation)

    def task_error(self, r_d, r):
        e = np.asarray(r_d, float) - np.asarray(r, float)
        if self.task_kind == "planar_posture":
            e[2] = wrap_angle(e[2])
        return e

    def reference(self, t):
        """(r_d, ṙ_d, r̈_d): the line, holding its end points outside [t0, t0 + T)."""
        zero = np.zeros(3)
        if t < self.ref_t0:
            return self.ref_start, zero, zero
        if t >= self.ref_t0 + self.ref_T:
            return self.ref_goal, zero, zero
        return self.ref_start + (t - self.ref_t0) * self.ref_rate, self.ref_rate, zero

    # --- closed loop ---------------------------------------------------------
    def damped_inverse(self, B):
        U, s, Vt = np.linalg.svd(B)
        V = Vt[:len(s)].T
        sigma_min = s[-1]
        th, lam_max = self.dls_threshold, self.dls_max_damping
        lam2 = 0.0 if sigma_min >= th else lam_max ** 2 * (1.0 - (sigma_min / th) ** 2)
        B_sharp = V @ np.diag(s / (s ** 2 + lam2)) @ U.T
        N = np.eye(B.shape[1]) - V @ V.T
        return B_sharp, N

    def rhs(self, t, x):
        model, data, n = self.model, self.data, self.n
        q, eta = x[:n], x[n:]
        S = self.S(q)
        Sdot_eta = self.Sdot_eta(q, eta)
        qdot = S @ eta

        # Kinematics: r, J (EE point, world frame), J̇q̇ (classical acceleration at q̈ = 0).
        pin.forwardKinematics(model, data, q, qdot, np.zeros(n))
        pin.updateFramePlacements(model, data)
        r = self._task(q, data.oMf[self.ee].translation)
        acc = pin.getFrameClassicalAcceleration(model, data, self.ee, pin.LOCAL_WORLD_ALIGNED).linear
        Jv = pin.computeFrameJacobian(model, data, q, self.ee, pin.LOCAL_WORLD_ALIGNED)[:3]
        if self.task_kind == "planar_posture":
            J = np.vstack([Jv[:2], self.yaw_signs])
            Jdot_qdot = np.array([acc[0], acc[1], 0.0])
        else:
            J, Jdot_qdot = Jv, acc
        B = J @ S
        Bdot_eta = Jdot_qdot + J @ Sdot_eta

        # Outer loop: resolved-acceleration control (eq. 10-11).
        r_d, rdot_d, rddot_d = self.reference(t)
        e = self.task_error(r_d, r)
        edot = rdot_d - B @ eta
        w = rddot_d + self.K1 * edot + self.K0 * e - Bdot_eta
        B_sharp, N = self.damped_inverse(B)
        a = B_sharp @ w
        if self.null_objective != "none" or self.null_damping > 0:
            z = -self.null_damping * eta
            if self.null_objective == "posture":
                grad_q = np.zeros(n)
                grad_q[3:] = -(q[3:] - self.preferred)
                z = z + self.null_gain * (S.T @ grad_q)
            a = a + N @ z

        # Dynamics terms (eq. 7-8).
        D = pin.crba(model, data, q)
        D = np.triu(D) + np.triu(D, 1).T
        h = pin.nonLinearEffects(model, data, q, qdot)   # C(q, q̇) q̇ + g(q)
        M = S.T @ D @ S
        m = S.T @ (D @ Sdot_eta + h)
        StS = S.T @ S

        # Inner loop: inverse dynamics (eq. 9), then the reduced plant (eq. 8).
        tau = np.linalg.solve(StS, m + M @ a)
        eta_dot = np.linalg.solve(M, StS @ tau - m)
        return np.concatenate([qdot, eta_dot])

    def initial_state(self):
        return np.concatenate([self.q0, self.eta0])

    def task_error_at(self, t, x):
        q = x[:self.n]
        return self.task_error(self.reference(t)[0], self.task_pose(q))

    def run(self, rtol, atol, t_eval=None) -> dict:
        T = float(self.scenario.duration)
        x0 = self.initial_state()
        start = time.perf_counter()
        sol = solve_ivp(self.rhs, (0.0, T), x0, method="RK45", rtol=rtol, atol=atol, t_eval=t_eval)
        wall = time.perf_counter() - start
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        errors = np.array([self.task_error_at(t, x) for t, x in zip(sol.t, sol.y.T)])
        norms = np.linalg.norm(errors, axis=1)
        final = errors[-1]
        return {"final_task_error": final, "final_task_error_norm": float(np.linalg.norm(final)),
                "peak_task_error_norm": float(norms.max()), "wall_time_s": wall,
                "nfev": int(sol.nfev), "t": sol.t, "x": sol.y.T}
