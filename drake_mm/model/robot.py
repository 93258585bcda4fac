"""The paper's kinematic and dynamic model of a wheeled mobile manipulator: the `Robot` API.

`Robot` is the public API (eq. 1-8): task posture r = f(q) (eq. 4), its
Jacobian J (eq. 5), the wheel constraint A(q) (eq. 3, 12), the configuration
kinematic model S(q) (eq. 2, 13), the posture kinematic model B = J S (eq. 6),
and the dynamics D q̈ + C q̇ + g = A λ + S τ (eq. 7) with its reduced form
M η̇ + m = SᵀS τ (eq. 8), M = SᵀDS, m = Sᵀ(D Ṡη + C(q, Sη) Sη + g).

(The paper prints eq. 8 as η̇ = -M⁻¹(m + SᵀSτ); premultiplying eq. 7 by Sᵀ
with q̇ = Sη gives η̇ = M⁻¹(SᵀSτ - m), which is what is implemented.)

It takes and returns numpy arrays; every quantity comes from `plant_model.PlantModel`, the
same code the LeafSystems run. Units are SI; q is in the description's order.
"""

import operator
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from drake_mm import kernels
from drake_mm.model.constraints import DifferentialDrive
from drake_mm.description.types import DescriptionError, RobotDescription
from drake_mm.model.loader import load_description
from drake_mm.kernels import wrap_angle  # noqa: F401 (part of the model API: heading errors)
from drake_mm.model.plant_builder import add_robot, position_indices
from drake_mm.model.plant_model import PlantModel


def rotation_log(R) -> np.ndarray:
    """axis·angle of a rotation (matrix or RotationMatrix), angle in [0, π]: the SO(3) log map."""
    return kernels.rotation_log(*kernels.floats(R.matrix() if isinstance(R, RotationMatrix) else R))


def orientation_error(rpy_desired, rpy) -> np.ndarray:
    """log(R_d R_eᵀ) in world: the rotation, as axis·angle, that takes R_e to R_d."""
    return kernels.orientation_error(*kernels.floats(rpy_desired, rpy))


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


def _forwarded(path: str, doc: str, convert=None, call: bool = False) -> property:
    """A read-only property that reads `path` (dotted attributes) of the Robot, called when `call`."""
    get = operator.attrgetter(path)

    def fget(self):
        value = get(self)() if call else get(self)
        return convert(value) if convert else value
    return property(fget, doc=doc)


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
        self.plant_model = PlantModel(plant, self.handles, description, constraint)
        self.constraint = self.plant_model.constraint
        self._context = plant.CreateDefaultContext()

    # --- sizes and names ------------------------------------------------------
    name = _forwarded("description.name", "The description's name.")
    position_names = _forwarded("description.position_names", "Names of q, in the description's order.")
    velocity_names = _forwarded("constraint.velocity_names", "Names of η, the actuator velocities.", list)
    num_positions = _forwarded("description.num_positions", "n, the size of q.")
    num_constraints = _forwarded("constraint.num_constraints", "k, the columns of A(q).")
    num_actuators = _forwarded("constraint.num_actuators", "m = n − k, the size of η and τ.")
    task_names = _forwarded("plant_model.task_names", "Names of r's rows.", call=True)
    task_units = _forwarded("plant_model.task_units", "Units of r's rows (and of task_error's).", call=True)
    task_error_names = _forwarded("plant_model.task_error_names", "The rows of task_error (for a pose: position, "
                                  "then the axis·angle rotation error).", call=True)

    # --- state helpers --------------------------------------------------------
    def _q(self, q):
        return _as_vector(q, self.num_positions, "q", ", ".join(self.position_names))

    def _eta(self, eta):
        return _as_vector(eta, self.num_actuators, "eta", ", ".join(self.velocity_names))

    def _context_at(self, q, qdot=None):
        """The Robot's plant context at (q, q̇) (q̇ = 0 when not given)."""
        self._set(q, qdot)
        return self._context

    def _set(self, q, qdot=None):
        q = self._q(q)
        self.plant.SetPositions(self._context, q)
        self.plant.SetVelocities(self._context, np.zeros(self.num_positions) if qdot is None else qdot)
        return q

    # --- kinematics -----------------------------------------------------------
    def end_effector_pose(self, q) -> RigidTransform:
        """X_WE, the end-effector frame in the world (the task's first frame when it has several)."""
        return self.plant_model.end_effector_pose(self._context_at(q))

    def end_effector_poses(self, q) -> list[RigidTransform]:
        """X_WE of every task frame, in r's order (one for a one-frame task)."""
        return self.plant_model.end_effector_poses(self._context_at(q))

    def task_pose(self, q) -> np.ndarray:
        """r = f(q) (eq. 4); for a planar posture (x_e, y_e, ψ_e), ψ_e unwrapped; for a pose
        (x, y, z, roll, pitch, yaw) of the end-effector frame, Drake's RPY in (−π, π]."""
        q = self._set(q)
        return self.plant_model.task_pose(self._context, q)

    def task_jacobian(self, q) -> np.ndarray:
        """J = ∂f/∂q (eq. 5), p×n; for a pose (J_v; J_ω), so J q̇ = (v, ω) of the end effector in world;
        the task frames' rows stacked in r's order when it has several."""
        return self.plant_model.task_jacobian(self._context_at(q))

    def task_error(self, r_desired, r) -> np.ndarray:
        return self.plant_model.task_error(r_desired, r)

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
        return self.plant_model.posture_kinematics(self._context, S, np.zeros(self.num_positions))[1]

    def posture_kinematics_bias(self, q, eta) -> np.ndarray:
        """Ḃ(q, η) η = J̇ S η + J Ṡ η, exact (the paper estimates it)."""
        q, eta = self._q(q), self._eta(eta)
        S = self.constraint.configuration_kinematics(q)
        self._set(q, S @ eta)
        return self.plant_model.posture_kinematics(self._context, S,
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
        return self.plant_model.mass_matrix(self._context_at(q))

    def coriolis(self, q, qdot) -> np.ndarray:
        """C(q, q̇) q̇ (eq. 7)."""
        return self.plant_model.coriolis(self._context_at(q, _as_vector(qdot, self.num_positions, "qdot", "")))

    def gravity(self, q) -> np.ndarray:
        """g(q) (eq. 7)."""
        return self.plant_model.gravity(self._context_at(q))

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
        `PlantModel.bias` (one inverse-dynamics pass) that the systems use, so
        the tests cross-check the two."""
        q, eta = self._q(q), self._eta(eta)
        S = self.constraint.configuration_kinematics(q)
        self._set(q, S @ eta)
        D = self.plant_model.mass_matrix(self._context)
        h = self.plant_model.coriolis(self._context) + self.plant_model.gravity(self._context)
        return kernels.reduced_model(D, h, S, self.constraint.configuration_kinematics_rate(q, eta))[1]


def load_robot(name_or_path: str | Path, plant_kind: str = "planar") -> Robot:
    """Loads a bundled robot ("paper_5dof") or a description file.

    Args:
        plant_kind: "planar" (PlanarJoint base, the default) or "dh" (the paper's
            literal prismatic-prismatic-revolute chain).
    """
    return Robot(load_description(name_or_path), plant_kind)
