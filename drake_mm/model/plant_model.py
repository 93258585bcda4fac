"""The paper's model of a wheeled mobile manipulator on one MultibodyPlant, at any scalar type.

`PlantModel` computes every quantity of the model (eq. 1-8) in one place from a plant
context whose positions (and velocities) are already set: the task posture r = f(q)
(eq. 4), its Jacobian J (eq. 5), B = J S (eq. 6), D and h = C q̇ + g (eq. 7), with S, Ṡη from
the base's constraint. The plant may be MultibodyPlant_[float], [AutoDiffXd] or
[Expression] (closed forms, exact gradients); `evaluate` gathers the float model at one
state into a `ModelAtState`, which the LeafSystems share, so they reuse the exact code that
the tests check. Units are SI; q is in the description's order.
"""

import dataclasses
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import RigidTransform, RollPitchYaw, RollPitchYaw_
from pydrake.multibody.plant import MultibodyPlant_
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces_
from pydrake.symbolic import Expression

from drake_mm import kernels
from drake_mm.model.constraints import make_base_constraint
from drake_mm.description.types import DescriptionError, RobotDescription
from drake_mm.model.plant_builder import RobotHandles, steering_index

_kV = JacobianWrtVariable.kV
# Per task kind: the names of r's rows, their units, and the names of the error r̃'s rows.
TASK_ROWS = {
    "planar_posture": (("x_e", "y_e", "psi_e"), ("m", "m", "rad"), ("x_e", "y_e", "psi_e")),
    "position": (("x_e", "y_e", "z_e"), ("m",) * 3, ("x_e", "y_e", "z_e")),
    "pose": (("x_e", "y_e", "z_e", "roll_e", "pitch_e", "yaw_e"), ("m",) * 3 + ("rad",) * 3,
             ("x_e", "y_e", "z_e", "axis_angle_x", "axis_angle_y", "axis_angle_z")),
}
SCALAR_TYPES = (float, AutoDiffXd, Expression)


def scalar_type_of(plant):
    """The scalar type T of a MultibodyPlant_[T] (float, AutoDiffXd or Expression)."""
    for T in SCALAR_TYPES:
        if isinstance(plant, MultibodyPlant_[T]):
            return T
    raise TypeError(f"expected a MultibodyPlant_[T] with T in float, AutoDiffXd, Expression; got {type(plant)}")


TASK_CODES = {"planar_posture": kernels.PLANAR_POSTURE, "position": kernels.POSITION, "pose": kernels.POSE}


@dataclasses.dataclass(frozen=True)
class TaskPart:
    """One frame of the task: its rows' label ("" for a one-frame task), kind, kernel code, rows of r and
    Drake frame."""
    label: str
    kind: str
    code: int
    size: int
    frame: object


class PlantModel:
    """The paper's model of one robot on one MultibodyPlant_[T]: f, J, J̇q̇, D, Cq̇ + g, evaluated
    from a plant context whose positions (and velocities) are already set.

    The plant may be any scalar type (float, AutoDiffXd, Expression); its
    positions and velocities are in the description's order (checked at build).
    `constraint` overrides the description's base kind with an explicit
    constraint object (e.g. `constraints.CustomConstraint`, float plants only).
    """

    def __init__(self, plant, handles: RobotHandles, description: RobotDescription, constraint=None):
        self.plant = plant
        self.scalar_type = scalar_type_of(plant)
        self.handles = handles
        self.description = description
        self.world = plant.world_frame()
        # The task's frames (one, or several: two hands), r stacking their rows in order.
        self.parts = [TaskPart(f.name, f.kind, TASK_CODES[f.kind], f.size,
                               plant.GetFrameByName(frame.name(), handles.model_instance))
                      for f, frame in zip(description.task_frames(), handles.task_frames)]
        # "planar_posture" | "position" | "pose" for a one-frame task, else "frames".
        self.task_kind = self.parts[0].kind if len(self.parts) == 1 else "frames"
        self.ee = self.parts[0].frame
        self.constraint = make_base_constraint(description) if constraint is None else constraint
        self.n = description.num_positions
        if self.constraint.n != self.n:
            raise ValueError(f"constraint: built for {self.constraint.n} positions, the robot has {self.n}")
        self._zero_acceleration = np.zeros(plant.num_velocities())
        self._origin = np.zeros(3)   # the end-effector point in its frame
        self._no_forces = MultibodyForces_[self.scalar_type](plant)
        if self.task_kind == "planar_posture":
            self.yaw_offset, self.yaw_signs = self._planar_yaw_model(handles)
        else:
            self.yaw_offset, self.yaw_signs = 0.0, np.zeros(self.n)   # unused: r has no yaw entry
        # g(q) ≡ 0 when the base rows are horizontal translations and a vertical turn and every
        # arm joint is a revolute about world up (planar_posture checks the axes): no body's
        # height changes, so the bias needs no gravity pass (the paper robot's fast path).
        self._gravity_free = (self.task_kind == "planar_posture"
                              and all(t == "revolute" for _, t in description.position_joints[3:]))
        # One kind code per frame: the compiled kernels' task argument.
        self.task_code = np.array([part.code for part in self.parts], dtype=np.int64)
        self._poses = [k for k, part in enumerate(self.parts) if part.kind == "pose"]
        self._rows = np.cumsum([0] + [part.size for part in self.parts])
        self._no_eta = np.zeros(0)
        # Float plant and a built-in base kind: `evaluate` runs as one compiled kernel after the plant calls.
        self._compiled = self.scalar_type is float and hasattr(self.constraint, "code")

    def _planar_yaw_model(self, handles):
        """ψ = ψ0 + Σ s_i q_i: exact and unwrapped when every revolute axis is vertical."""
        plant = handles.plant   # always the float plant: this is construction-time geometry
        ctx = plant.CreateDefaultContext()
        signs = np.zeros(self.n)
        signs[2] = 1.0   # the heading turns about the floor normal (plant_builder checks it)
        steer = steering_index(self.description)   # a branch: steering does not turn the end effector
        for i, joint in enumerate(handles.joints[-(self.n - 3):] if self.n > 3 else [], start=3):
            if joint.type_name() == "revolute" and i != steer:
                axis = joint.frame_on_parent().CalcPoseInWorld(ctx).rotation().col(2)
                if abs(abs(axis[2]) - 1.0) > 1e-9:
                    rows = len(self.description.joints)
                    field = f"joints[{i}]" if i < rows else f"arm_model.file (joint {joint.name()!r})"
                    raise DescriptionError(self.description.source, field,
                                           "task 'planar_posture' needs every revolute joint to turn "
                                           "about world up; use task kind 'position' for a 3D arm")
                signs[i] = np.sign(axis[2])
        R = handles.end_effector_frame.CalcPoseInWorld(ctx).rotation().matrix()
        if math.hypot(R[0, 0], R[1, 0]) < 1e-9:
            raise DescriptionError(self.description.source, "task",
                                   "the end-effector x axis is vertical, so its yaw ψ_e is undefined")
        return math.atan2(R[1, 0], R[0, 0]), signs

    @property
    def task_size(self) -> int:
        """p: 3 per planar_posture or position frame, 6 per pose frame."""
        return int(self._rows[-1])

    def _row_names(self, column: int) -> list[str]:
        return [f"{part.label}.{name}" if len(self.parts) > 1 else name
                for part in self.parts for name in TASK_ROWS[part.kind][column]]

    def task_names(self) -> list[str]:
        """r's rows: x_e, y_e, ... for one frame; label.x_e, ... per frame for several."""
        return self._row_names(0)

    def task_units(self) -> list[str]:
        return [unit for part in self.parts for unit in TASK_ROWS[part.kind][1]]

    def task_error_names(self) -> list[str]:
        """Names of r̃'s rows (task_error); for a pose its last three are not RPY differences
        but the rotation error log(R_d R_eᵀ) as an axis·angle vector in world (units: task_units)."""
        return self._row_names(2)

    def task_rows(self, k: int) -> slice:
        """The rows of r (and J, B, r̃) that task frame k fills."""
        return slice(int(self._rows[k]), int(self._rows[k + 1]))

    def task_error(self, r_desired, r):
        """r̃ = r_d − r (eq. 10) per frame: the yaw difference wrapped to [-π, π) (planar_posture);
        for a pose, (p_d − p, log(R_d R_eᵀ)) with R from the roll-pitch-yaw entries, the
        orientation error an axis·angle in world (its norm is the rotation angle, ≤ π)."""
        return kernels.task_error(self.task_code, *kernels.floats(r_desired, r))

    def task_reference_rates(self, r_desired, rdot_desired, rddot_desired):
        """(ṙ_d, r̈_d) in the coordinates of J q̇ (= B η): unchanged for planar_posture and
        position rows; for a pose frame its RPY rates become the world angular velocity ω_d = E ṙpy_d
        and acceleration α_d = E r̈py_d + Ė ṙpy_d (its position rows are unchanged)."""
        if not self._poses:
            return rdot_desired, rddot_desired
        rdot, rddot = np.array(rdot_desired, float), np.array(rddot_desired, float)
        for k in self._poses:
            rows = slice(self.task_rows(k).start + 3, self.task_rows(k).stop)
            rates = kernels.pose_reference_rates(*kernels.floats(*(np.asarray(x, float)[rows] for x in (
                r_desired, rdot_desired, rddot_desired))))
            rdot[rows], rddot[rows] = rates[:3], rates[3:]
        return rdot, rddot

    # --- kinematics (eq. 4-6) -------------------------------------------------
    def end_effector_pose(self, context) -> RigidTransform:
        """X_WE of the task's first frame."""
        return self.ee.CalcPoseInWorld(context)

    def end_effector_poses(self, context) -> list[RigidTransform]:
        """X_WE of every task frame, in r's order."""
        return [part.frame.CalcPoseInWorld(context) for part in self.parts]

    def task_pose(self, context, q):
        parts = []
        for part in self.parts:
            X = part.frame.CalcPoseInWorld(context)
            if part.kind == "pose":
                parts.append(np.concatenate([X.translation(), RollPitchYaw_[self.scalar_type](X.rotation()).vector()]))
                continue
            r = kernels.zeros_for(3, q, X.translation())
            kernels.run(kernels.task_position_part, part.code, X.translation(), q, self.yaw_offset,
                        self.yaw_signs, r)
            parts.append(r)
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def _spatial_jacobian(self, context, frame):
        return self.plant.CalcJacobianSpatialVelocity(context, _kV, frame, self._origin, self.world, self.world)

    def _spatial_bias(self, context, frame):
        return self.plant.CalcBiasSpatialAcceleration(context, _kV, frame, self._origin, self.world,
                                                      self.world).get_coeffs()

    def task_jacobian(self, context):
        """p×n: per frame, (J_v; J_ω) of the end effector in world for a pose (so J q̇ = (v, ω), not
        ∂r/∂q of the RPY entries), ∂r/∂q otherwise."""
        blocks = []
        for part in self.parts:
            Js = self._spatial_jacobian(context, part.frame)
            J = kernels.zeros_for((part.size, self.n), Js)
            kernels.run(kernels.task_jacobian_from_spatial, part.code, Js, self.yaw_signs, J)
            blocks.append(J)
        return blocks[0] if len(blocks) == 1 else np.vstack(blocks)

    def task_jacobian_rate_term(self, context):
        """J̇ q̇ for the velocities set in `context` (the yaw row of J is constant); for a pose,
        the spatial bias acceleration (translational; rotational) of the end effector in world."""
        blocks = []
        for part in self.parts:
            bias = self._spatial_bias(context, part.frame)
            out = kernels.zeros_for(part.size, bias)
            kernels.run(kernels.task_bias_from_spatial, part.code, bias, out)
            blocks.append(out)
        return blocks[0] if len(blocks) == 1 else np.concatenate(blocks)

    # --- dynamics (eq. 7) -----------------------------------------------------
    def mass_matrix(self, context):
        return self.plant.CalcMassMatrix(context)

    def bias(self, context):
        """h = C(q, q̇) q̇ + g(q) in one recursive Newton-Euler pass (inverse dynamics at q̈ = 0)."""
        h = self.plant.CalcInverseDynamics(context, self._zero_acceleration, self._no_forces)
        # CalcInverseDynamics sees only the forces passed in: gravity (a force element) is added
        # here, unless it provably does no work (every body keeps its height: see __init__).
        return h if self._gravity_free else h - self.plant.CalcGravityGeneralizedForces(context)

    def coriolis(self, context):
        """C(q, q̇) q̇ for the velocities set in `context`."""
        return self.plant.CalcBiasTerm(context)

    def gravity(self, context):
        """g(q) with the paper's sign (on the left of eq. 7): g = −τ_g."""
        return -self.plant.CalcGravityGeneralizedForces(context)

    def evaluate(self, context, q, qdot, eta=None) -> "ModelAtState":
        """All model quantities at the state already set in `context` (positions q, velocities q̇);
        η = η(q̇) when not given.

        The plant calls are the cheapest that give them (one spatial Jacobian, one spatial bias
        acceleration, the mass matrix, one inverse-dynamics pass, the end-effector pose); the rest
        is one compiled kernel."""
        D, h = self.plant.CalcMassMatrix(context), self.bias(context)
        c = self.constraint
        if self._compiled:
            plant, origin, world = self.plant, self._origin, self.world
            if len(self.parts) == 1:
                X = self.ee.CalcPoseInWorld(context)
                Js = plant.CalcJacobianSpatialVelocity(context, _kV, self.ee, origin, world, world)
                bias = plant.CalcBiasSpatialAcceleration(context, _kV, self.ee, origin, world, world).get_coeffs()
                p_WE, poses = X.translation(), (X,)
            else:   # the frames' Jacobians, biases and positions stacked, for one kernel call
                poses = self.end_effector_poses(context)
                Js = np.vstack([plant.CalcJacobianSpatialVelocity(context, _kV, part.frame, origin, world, world)
                                for part in self.parts])
                bias = np.concatenate([plant.CalcBiasSpatialAcceleration(context, _kV, part.frame, origin, world,
                                                                         world).get_coeffs() for part in self.parts])
                p_WE = np.concatenate([X.translation() for X in poses])
            eta, S, Sdot_eta, B, Bdot_eta, r = kernels.split_model_kinematics(*kernels.model_kinematics(
                c.code, c.wheelbase, self.task_code, q, qdot, self._no_eta if eta is None else eta, Js, bias,
                self.yaw_signs, p_WE, self.yaw_offset), self.n)
            for k in self._poses:
                r[self.task_rows(k).start + 3:self.task_rows(k).stop] = RollPitchYaw(poses[k].rotation()).vector()
        else:
            eta = c.actuator_velocities(q, qdot) if eta is None else eta
            S = c.configuration_kinematics(q)
            Sdot_eta = c.configuration_kinematics_rate(q, eta)
            _, B, Bdot_eta = self.posture_kinematics(context, S, Sdot_eta)
            r = self.task_pose(context, q)
        # Positional, in field order (keywords cost 0.7 µs more per evaluation).
        return ModelAtState(q, qdot, eta, S, Sdot_eta, D, h, r, B, Bdot_eta)

    def posture_kinematics(self, context, S, Sdot_eta):
        """(J, B = J S, Ḃη = J̇ q̇ + J Ṡ η) for the velocities q̇ = S η set in `context`."""
        J = self.task_jacobian(context)
        Jdot_qdot = self.task_jacobian_rate_term(context)
        B = kernels.zeros_for((self.task_size, S.shape[1]), J, S)
        Bdot_eta = kernels.zeros_for(self.task_size, J, S)
        kernels.run(kernels.posture_kinematics, J, S, Jdot_qdot, Sdot_eta, B, Bdot_eta)
        return J, B, Bdot_eta


@dataclasses.dataclass(slots=True)
class ModelAtState:
    """The model at one state: every quantity the controllers and the projection use.

    Computed once per state by `PlantModel.evaluate` (in the diagram, once per
    derivative evaluation by `ModelAtStateEvaluator`) and shared, so D, h, J, ... are
    never computed twice for the same state.
    """
    q: np.ndarray          # positions (n)
    qdot: np.ndarray       # q̇ (n); S η up to the constraint drift
    eta: np.ndarray        # actuator velocities (n − k)
    S: np.ndarray          # S(q), eq. 13
    Sdot_eta: np.ndarray   # Ṡ η
    D: np.ndarray          # mass matrix, eq. 7
    h: np.ndarray          # C(q, q̇) q̇ + g(q)
    r: np.ndarray          # task pose f(q), eq. 4
    B: np.ndarray          # J S, eq. 6 (J: PlantModel.task_jacobian)
    Bdot_eta: np.ndarray   # Ḃ η = J̇ q̇ + J Ṡ η

    def reduced(self):
        """(M, m) of eq. 8: M = SᵀDS, m = Sᵀ(D Ṡη + h)."""
        return kernels.reduced_model(self.D, self.h, self.S, self.Sdot_eta)
