"""The paper's kinematic and dynamic model of a wheeled mobile manipulator.

`Robot` is the public API (eq. 1-8): task posture r = f(q) (eq. 4), its
Jacobian J (eq. 5), the wheel constraint A(q) (eq. 3, 12), the configuration
kinematic model S(q) (eq. 2, 13), the posture kinematic model B = J S (eq. 6),
and the dynamics D q̈ + C q̇ + g = A λ + S τ (eq. 7) with its reduced form
M η̇ + m = SᵀS τ (eq. 8), M = SᵀDS, m = Sᵀ(D Ṡη + C(q, Sη) Sη + g).

(The paper prints eq. 8 as η̇ = -M⁻¹(m + SᵀSτ); premultiplying eq. 7 by Sᵀ
with q̇ = Sη gives η̇ = M⁻¹(SᵀSτ - m), which is what is implemented.)

Every quantity is computed in one place, `ModelTerms`, from a plant context
whose positions (and velocities) are already set, so the LeafSystems reuse the
exact code that the tests check. Units are SI; q is in the description's order.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RollPitchYaw_, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces_

from drake_mm import kernels
from drake_mm.constraints import DifferentialDrive, make_base_constraint
from drake_mm.description import DescriptionError, RobotDescription, load_description
from drake_mm.plant_builder import RobotHandles, add_robot, position_indices, steering_index

_kV = JacobianWrtVariable.kV


def _scalar_of(plant):
    """The scalar type T of a MultibodyPlant_[T]."""
    from pydrake.autodiffutils import AutoDiffXd
    from pydrake.symbolic import Expression
    name = type(plant).__name__
    return AutoDiffXd if "AutoDiff" in name else Expression if "Expression" in name else float


def rpy_rate_matrix(rpy):
    """E(rpy) with ω_W = E ṙpy for Drake's roll-pitch-yaw R = Rz(y) Ry(p) Rx(r)."""
    return kernels.rpy_rate_matrix(np.ascontiguousarray(rpy, float))


def rpy_rate_matrix_dot(rpy, rpy_dot):
    """Ė(rpy, ṙpy), so that α_W = E r̈py + Ė ṙpy."""
    return kernels.rpy_rate_matrix_dot(np.ascontiguousarray(rpy, float), np.ascontiguousarray(rpy_dot, float))


def rotation_log(R) -> np.ndarray:
    """axis·angle of a rotation (matrix or RotationMatrix), angle in [0, π]: the SO(3) log map."""
    R = R if isinstance(R, RotationMatrix) else RotationMatrix(np.asarray(R, float))
    aa = R.ToAngleAxis()
    return aa.axis() * aa.angle()


def orientation_error(rpy_desired, rpy) -> np.ndarray:
    """log(R_d R_eᵀ) in world: the rotation, as axis·angle, that takes R_e to R_d."""
    return kernels.orientation_error(np.ascontiguousarray(rpy_desired, float), np.ascontiguousarray(rpy, float))


def wrap_angle(x):
    """Maps angles to [-π, π): the heading error of a turn, not its winding."""
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


class ModelTerms:
    """f, J, J̇q̇, D, Cq̇, g of one robot on one plant, from a prepared context.

    The plant may be any scalar type (float, AutoDiffXd, Expression); its
    positions and velocities are in the description's order (checked at build).
    `constraint` overrides the description's base kind with an explicit
    constraint object (e.g. `constraints.CustomConstraint`, float plants only).
    """

    def __init__(self, plant, handles: RobotHandles, description: RobotDescription, constraint=None):
        self.plant = plant
        self.handles = handles
        self.description = description
        self.task_kind = description.task.kind
        self.world = plant.world_frame()
        self.ee = plant.GetFrameByName("end_effector", handles.model_instance)
        self.constraint = make_base_constraint(description) if constraint is None else constraint
        self.n = description.num_positions
        if self.constraint.n != self.n:
            raise ValueError(f"constraint: built for {self.constraint.n} positions, the robot has {self.n}")
        self._zero_acceleration = np.zeros(plant.num_velocities())
        self._origin = np.zeros(3)   # the end-effector point in its frame
        self._no_forces = MultibodyForces_[_scalar_of(plant)](plant)
        if self.task_kind == "planar_posture":
            self.yaw_offset, self.yaw_signs = self._planar_yaw_model(handles)
        # g(q) ≡ 0 when the base rows are horizontal translations and a vertical turn and every
        # arm joint is a revolute about world up (planar_posture checks the axes): no body's
        # height changes, so the bias needs no gravity pass (the paper robot's fast path).
        self._gravity_free = (self.task_kind == "planar_posture"
                              and all(t == "revolute" for _, t in description.position_joints[3:]))
        self.task_code = {"planar_posture": kernels.PLANAR_POSTURE, "position": kernels.POSITION,
                           "pose": kernels.POSE}[self.task_kind]
        if self.task_kind != "planar_posture":
            self.yaw_offset, self.yaw_signs = 0.0, np.zeros(self.n)   # unused: r has no yaw entry
        self._no_eta = np.zeros(0)
        # Float plant and a built-in base kind: `evaluate` runs as one compiled kernel after the plant calls.
        self._compiled = _scalar_of(plant) is float and hasattr(self.constraint, "code")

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
        """p: 3 (planar_posture, position) or 6 (pose)."""
        return 6 if self.task_kind == "pose" else 3

    def task_names(self) -> list[str]:
        if self.task_kind == "pose":
            return ["x_e", "y_e", "z_e", "roll_e", "pitch_e", "yaw_e"]
        return ["x_e", "y_e", "psi_e"] if self.task_kind == "planar_posture" else ["x_e", "y_e", "z_e"]

    def task_units(self) -> list[str]:
        if self.task_kind == "pose":
            return ["m", "m", "m", "rad", "rad", "rad"]
        return ["m", "m", "rad"] if self.task_kind == "planar_posture" else ["m", "m", "m"]

    def task_error_names(self) -> list[str]:
        """Names of r̃'s rows (task_error); for a pose its last three are not RPY differences
        but the rotation error log(R_d R_eᵀ) as an axis·angle vector in world (units: task_units)."""
        if self.task_kind == "pose":
            return ["x_e", "y_e", "z_e", "axis_angle_x", "axis_angle_y", "axis_angle_z"]
        return self.task_names()

    def task_error(self, r_desired, r):
        """r̃ = r_d − r (eq. 10): the yaw difference wrapped to [-π, π) (planar_posture);
        for a pose, (p_d − p, log(R_d R_eᵀ)) with R from the roll-pitch-yaw entries, the
        orientation error an axis·angle in world (its norm is the rotation angle, ≤ π)."""
        return kernels.task_error(self.task_code, np.ascontiguousarray(r_desired, dtype=float),
                                 np.ascontiguousarray(r, dtype=float))

    def task_reference_rates(self, r_desired, rdot_desired, rddot_desired):
        """(ṙ_d, r̈_d) in the coordinates of J q̇ (= B η): unchanged for planar_posture and
        position; for a pose the RPY rates become the world angular velocity ω_d = E ṙpy_d
        and acceleration α_d = E r̈py_d + Ė ṙpy_d (the position rows are unchanged)."""
        if self.task_kind != "pose":
            return rdot_desired, rddot_desired
        rates = kernels.pose_reference_rates(*(np.ascontiguousarray(np.asarray(x, float)[3:]) for x in (r_desired, rdot_desired,
                                                                                    rddot_desired)))
        return (np.concatenate([rdot_desired[:3], rates[:3]]), np.concatenate([rddot_desired[:3], rates[3:]]))

    # --- kinematics (eq. 4-6) -------------------------------------------------
    def end_effector_pose(self, context) -> RigidTransform:
        return self.ee.CalcPoseInWorld(context)

    def task_pose(self, context, q):
        X = self.ee.CalcPoseInWorld(context)
        if self.task_kind == "pose":
            rpy = RollPitchYaw_[_scalar_of(self.plant)](X.rotation()).vector()
            return np.concatenate([X.translation(), rpy])
        r = kernels.zeros_for(3, q, X.translation())
        kernels.run(kernels.task_position_part, self.task_code, X.translation(), q, self.yaw_offset,
                    self.yaw_signs, r)
        return r

    def _spatial_jacobian(self, context):
        return self.plant.CalcJacobianSpatialVelocity(context, _kV, self.ee, self._origin, self.world, self.world)

    def _spatial_bias(self, context):
        return self.plant.CalcBiasSpatialAcceleration(context, _kV, self.ee, self._origin, self.world,
                                                      self.world).get_coeffs()

    def task_jacobian(self, context):
        """p×n: (J_v; J_ω) of the end effector in world for a pose (so J q̇ = (v, ω), not ∂r/∂q
        of the RPY entries), ∂r/∂q otherwise."""
        Js = self._spatial_jacobian(context)
        J = kernels.zeros_for((self.task_size, self.n), Js)
        kernels.run(kernels.task_jacobian_from_spatial, self.task_code, Js, self.yaw_signs, J)
        return J

    def task_jacobian_rate_term(self, context):
        """J̇ q̇ for the velocities set in `context` (the yaw row of J is constant); for a pose,
        the spatial bias acceleration (translational; rotational) of the end effector in world."""
        bias = self._spatial_bias(context)
        out = kernels.zeros_for(self.task_size, bias)
        kernels.run(kernels.task_bias_from_spatial, self.task_code, bias, out)
        return out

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

    def evaluate(self, context, q, qdot, eta=None) -> "ModelValues":
        """All model quantities at the state already set in `context` (positions q, velocities q̇);
        η = η(q̇) when not given.

        The plant calls are the cheapest that give them (one spatial Jacobian, one spatial bias
        acceleration, the mass matrix, one inverse-dynamics pass, the end-effector pose); the rest
        is one compiled kernel."""
        D, h = self.plant.CalcMassMatrix(context), self.bias(context)
        c = self.constraint
        if self._compiled:
            X = self.ee.CalcPoseInWorld(context)
            plant, ee, origin, world = self.plant, self.ee, self._origin, self.world
            eta, S, Sdot_eta, B, Bdot_eta, r = kernels.split_model_kinematics(*kernels.model_kinematics(
                c.code, c.wheelbase, self.task_code, q, qdot, self._no_eta if eta is None else eta,
                plant.CalcJacobianSpatialVelocity(context, _kV, ee, origin, world, world),
                plant.CalcBiasSpatialAcceleration(context, _kV, ee, origin, world, world).get_coeffs(),
                self.yaw_signs, X.translation(), self.yaw_offset), self.n)
            if self.task_kind == "pose":
                r[3:] = RollPitchYaw(X.rotation()).vector()
        else:
            eta = c.actuator_velocities(q, qdot) if eta is None else eta
            S = c.configuration_kinematics(q)
            Sdot_eta = c.configuration_kinematics_rate(q, eta)
            _, B, Bdot_eta = self.posture_kinematics(context, S, Sdot_eta)
            r = self.task_pose(context, q)
        # Positional, in field order (keywords cost 0.7 µs more per evaluation).
        return ModelValues(q, qdot, eta, S, Sdot_eta, D, h, r, B, Bdot_eta)

    def posture_kinematics(self, context, S, Sdot_eta):
        """(J, B = J S, Ḃη = J̇ q̇ + J Ṡ η) for the velocities q̇ = S η set in `context`."""
        J = self.task_jacobian(context)
        Jdot_qdot = self.task_jacobian_rate_term(context)
        B = kernels.zeros_for((self.task_size, S.shape[1]), J, S)
        Bdot_eta = kernels.zeros_for(self.task_size, J, S)
        kernels.run(kernels.posture_kinematics, J, S, Jdot_qdot, Sdot_eta, B, Bdot_eta)
        return J, B, Bdot_eta


@dataclasses.dataclass(slots=True)
class ModelValues:
    """The model at one state: every quantity the controllers and the projection use.

    Computed once per state by `ModelTerms.evaluate` (in the diagram, once per
    derivative evaluation by `ModelEvaluator`) and shared, so D, h, J, ... are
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
    B: np.ndarray          # J S, eq. 6 (J: ModelTerms.task_jacobian)
    Bdot_eta: np.ndarray   # Ḃ η = J̇ q̇ + J Ṡ η

    def reduced(self):
        """(M, m) of eq. 8: M = SᵀDS, m = Sᵀ(D Ṡη + h)."""
        return kernels.reduced_model(self.D, self.h, self.S, self.Sdot_eta)


def _as_vector(x, size: int, name: str, what: str) -> np.ndarray:
    try:
        v = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {size} numbers ({what}), got {x!r}") from None
    if v.size != size or np.ndim(x) > 1 and np.shape(x)[-1] != size:
        raise ValueError(f"{name}: expected {size} values ({what}), got shape {np.shape(x)}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected finite values, got {v}")
    return v


class Robot:
    """A wheeled mobile manipulator: the model API of the paper (eq. 1-8).

    Build with `load_robot`. Methods take q in the description's order and
    return numpy arrays in SI units; the plant is a MultibodyPlant without
    SceneGraph used only for these computations.
    """

    def __init__(self, description: RobotDescription, plant_kind: str = "planar", constraint=None):
        """Args:
            constraint: an explicit constraint object (A, S, Ṡη, ...) instead of the one
                of `description.base.kind`, e.g. `constraints.CustomConstraint(A_fn, n)`.
        """
        self.description = description
        self.plant_kind = plant_kind
        plant = MultibodyPlant(time_step=0.0)
        self.handles = add_robot(plant, description, plant_kind)
        plant.Finalize()
        if not np.array_equal(position_indices(self.handles), np.arange(plant.num_positions())):
            raise AssertionError("plant position order differs from the description's")
        self.plant = plant
        self.terms = ModelTerms(plant, self.handles, description, constraint)
        self.constraint = self.terms.constraint
        self._context = plant.CreateDefaultContext()

    # --- sizes and names ------------------------------------------------------
    @property
    def name(self) -> str:
        return self.description.name

    @property
    def position_names(self) -> list[str]:
        return self.description.position_names

    @property
    def velocity_names(self) -> list[str]:
        """Names of η, the actuator velocities."""
        return list(self.constraint.velocity_names)

    @property
    def num_positions(self) -> int:
        return self.description.num_positions

    @property
    def num_constraints(self) -> int:
        return self.constraint.num_constraints

    @property
    def num_actuators(self) -> int:
        return self.constraint.num_actuators

    @property
    def task_names(self) -> list[str]:
        return self.terms.task_names()

    @property
    def task_units(self) -> list[str]:
        return self.terms.task_units()

    @property
    def task_error_names(self) -> list[str]:
        """The rows of task_error (for a pose: position, then the axis·angle rotation error)."""
        return self.terms.task_error_names()

    # --- state helpers --------------------------------------------------------
    def _q(self, q):
        return _as_vector(q, self.num_positions, "q", ", ".join(self.position_names))

    def _eta(self, eta):
        return _as_vector(eta, self.num_actuators, "eta", ", ".join(self.velocity_names))

    def _set(self, q, qdot=None):
        q = self._q(q)
        self.plant.SetPositions(self._context, q)
        self.plant.SetVelocities(self._context, np.zeros(self.num_positions) if qdot is None else qdot)
        return q

    # --- kinematics -----------------------------------------------------------
    def end_effector_pose(self, q) -> RigidTransform:
        """X_WE, the end-effector frame in the world."""
        self._set(q)
        return self.terms.end_effector_pose(self._context)

    def task_pose(self, q) -> np.ndarray:
        """r = f(q) (eq. 4); for a planar posture (x_e, y_e, ψ_e), ψ_e unwrapped; for a pose
        (x, y, z, roll, pitch, yaw) of the end-effector frame, Drake's RPY in (−π, π]."""
        q = self._set(q)
        return self.terms.task_pose(self._context, q)

    def task_jacobian(self, q) -> np.ndarray:
        """J = ∂f/∂q (eq. 5), p×n; for a pose (J_v; J_ω), so J q̇ = (v, ω) of the end effector in world."""
        self._set(q)
        return self.terms.task_jacobian(self._context)

    def task_error(self, r_desired, r) -> np.ndarray:
        return self.terms.task_error(r_desired, r)

    def constraint_matrix(self, q) -> np.ndarray:
        """A(q), n×k (eq. 3, 12): the constraints are Aᵀq̇ = 0."""
        return self.constraint.constraint_matrix(self._q(q))

    def configuration_kinematics(self, q) -> np.ndarray:
        """S(q), n×(n−k) (eq. 2, 13): q̇ = S(q) η, with AᵀS = 0."""
        return self.constraint.configuration_kinematics(self._q(q))

    def posture_kinematics(self, q) -> np.ndarray:
        """B(q) = J(q) S(q) (eq. 6): ṙ = B η."""
        q = self._set(q)
        S = self.constraint.configuration_kinematics(q)
        return self.terms.posture_kinematics(self._context, S, np.zeros(self.num_positions))[1]

    def posture_kinematics_bias(self, q, eta) -> np.ndarray:
        """Ḃ(q, η) η = J̇ S η + J Ṡ η, exact (the paper estimates it)."""
        q, eta = self._q(q), self._eta(eta)
        S = self.constraint.configuration_kinematics(q)
        self._set(q, S @ eta)
        return self.terms.posture_kinematics(self._context, S,
                                             self.constraint.configuration_kinematics_rate(q, eta))[2]

    def actuator_velocities(self, q, qdot) -> np.ndarray:
        """η from q̇ (exact when the constraint holds)."""
        return self.constraint.actuator_velocities(self._q(q), _as_vector(qdot, self.num_positions, "qdot", ""))

    def constraint_residual(self, q, qdot) -> np.ndarray:
        """Aᵀq̇: zero for motions the wheels allow."""
        return self.constraint_matrix(q).T @ _as_vector(qdot, self.num_positions, "qdot", "")

    # --- wheels (differential drive) ------------------------------------------
    def _wheel_geometry(self):
        base = self.description.base
        if not isinstance(self.constraint, DifferentialDrive):
            raise ValueError(f"wheel speeds and torques are defined for a differential_drive base; "
                             f"this robot's constraint is {self.constraint.kind}")
        missing = [f for f in ("wheel_radius", "axle_track") if getattr(base, f) is None]
        if missing:
            raise DescriptionError(self.description.source, "base", f"has no {' or '.join(missing)}; expected "
                                   "both (in length_unit) to convert between η and the wheels")
        return base.wheel_radius, base.axle_track

    def wheel_speeds(self, eta) -> np.ndarray:
        """(ω_left, ω_right) in rad/s from η = (v, φ̇, ...)."""
        r, b = self._wheel_geometry()
        return np.array(DifferentialDrive.wheel_speeds(self._eta(eta), r, b))

    def wheel_torques(self, tau) -> np.ndarray:
        """(τ_left, τ_right) in N·m from τ = (F along the heading, T about up, ...);
        F v + T φ̇ = τ_L ω_L + τ_R ω_R."""
        r, b = self._wheel_geometry()
        tau = _as_vector(tau, self.num_actuators, "tau", ", ".join(self.velocity_names))
        return np.array(DifferentialDrive.wheel_torques(tau, r, b))

    # --- dynamics -------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """D(q), n×n (eq. 7)."""
        self._set(q)
        return self.terms.mass_matrix(self._context)

    def coriolis(self, q, qdot) -> np.ndarray:
        """C(q, q̇) q̇ (eq. 7)."""
        self._set(q, _as_vector(qdot, self.num_positions, "qdot", ""))
        return self.terms.coriolis(self._context)

    def gravity(self, q) -> np.ndarray:
        """g(q) (eq. 7)."""
        self._set(q)
        return self.terms.gravity(self._context)

    def kinetic_energy(self, q, qdot) -> float:
        qdot = _as_vector(qdot, self.num_positions, "qdot", "")
        return 0.5 * qdot @ self.mass_matrix(q) @ qdot

    def reduced_mass_matrix(self, q) -> np.ndarray:
        """M(q) = SᵀDS, (n−k)×(n−k) (eq. 8)."""
        S = self.configuration_kinematics(q)
        zero = np.zeros(self.num_positions)
        return kernels.reduced_model(self.mass_matrix(q), zero, S, zero)[0]

    def reduced_bias(self, q, eta) -> np.ndarray:
        """m(q, η) = Sᵀ(D Ṡη + C(q, Sη) Sη + g(q)) (eq. 8).

        Computed through CalcBiasTerm and the gravity forces, not through
        `ModelTerms.bias` (one inverse-dynamics pass) that the systems use, so
        the tests cross-check the two."""
        q, eta = self._q(q), self._eta(eta)
        S = self.constraint.configuration_kinematics(q)
        self._set(q, S @ eta)
        D = self.terms.mass_matrix(self._context)
        h = self.terms.coriolis(self._context) + self.terms.gravity(self._context)
        return kernels.reduced_model(D, h, S, self.constraint.configuration_kinematics_rate(q, eta))[1]


def load_robot(name_or_path: str | Path, plant_kind: str = "planar") -> Robot:
    """Loads a bundled robot ("paper_5dof") or a description file.

    Args:
        plant_kind: "planar" (PlanarJoint base, the default) or "dh" (the paper's
            literal prismatic-prismatic-revolute chain).
    """
    return Robot(load_description(name_or_path), plant_kind)
