"""The paper's cascade (Section 4): inverse dynamics inside, RAC outside.

Inner loop (eq. 9):  τ = (SᵀS)⁻¹ (m(q, η) + M(q) a)  cancels eq. 8, so η̇ = a.
Outer loop (eq. 10-11): choose a with B a = r̈_d + K1 ė + K0 e − Ḃη, which
makes the task error e = r_d − r obey ë + K1 ė + K0 e = 0 while B has full
row rank. For a 'pose' task (p = 6) e's orientation part is log(R_d R_eᵀ) and
ė, ë use ω_d − ω, α_d − α (the reference's RPY rates converted to world
angular velocity and acceleration): exact for the position rows; for the
rotation rows d/dt log(R_d R_eᵀ) = ω_d − ω holds to first order in the error
(the SO(3) log's Jacobian is I + O(|e|)), the classical resolved-acceleration
orientation law (Luh, Walker & Paul 1980), which still converges from large
errors (< π) but not along exactly the linear error dynamics. (The paper prints ṙ_d inside eq. 11; differentiating ṙ = Bη gives
r̈ = B η̇ + Ḃη, so it is r̈_d.) Ḃη is exact here; the paper estimates it.

Redundancy (the paper robot has 4 actuators for a 3-D task, and φ̇, θ̇4 move
the end effector identically): a = B# w + N z, with B# a damped least-squares
inverse that equals B⁺ away from singularities, N the projector onto the null
space of B, and z the gradient of a configurable objective (a preferred arm
posture, or Bayle's manipulability √det(BBᵀ)) minus a damping of η.
"""

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff

from drake_mm import kernels
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState, input_vector
from drake_mm.systems.model_at_state import ModelAtStateInput
from drake_mm.model.plant_model import PlantModel
from drake_mm.systems.plant_cache import declare_plant_context_cache
from drake_mm.scenario.controller_config import ControllerConfig, per_coordinate

# The kernel's code per objective: manipulability's gradient is computed here (AutoDiff) and given to it.
_OBJECTIVE_CODES = {"none": kernels.OBJECTIVE_NONE, "posture": kernels.OBJECTIVE_POSTURE,
                    "manipulability": kernels.OBJECTIVE_GIVEN}


class ResolvedAccelerationLaw:
    """eq. 10-11 on the model at a state: a ControllerConfig's gains, damped least-squares inverse and
    null-space motion. The RAC system and the task-space QP (systems/qp_controller.py) share it, so they
    resolve the redundancy alike."""

    def __init__(self, plant_model: PlantModel, config: ControllerConfig, initial_positions):
        p = plant_model.task_size
        try:
            K0, K1 = per_coordinate(config.K0, p), per_coordinate(config.K1, p)
        except ValueError as e:
            raise ValueError(f"controller gains K0, K1: {e} (the task coordinates {plant_model.task_names()})") from None
        self.gains = np.vstack([K0, K1])
        self.task_code = plant_model.task_code
        # Typed once here: numba compiles one specialization per argument type (NullSpaceConfig(gain=25) holds an int).
        dls, null = config.damped_least_squares, config.null_space
        self.threshold, self.max_damping = float(dls.threshold), float(dls.max_damping)
        self.objective_code = _OBJECTIVE_CODES[null.objective]
        self.null_gain, self.null_damping = float(null.gain), float(null.damping)
        preferred = null.preferred_arm_positions
        self.preferred = np.asarray(initial_positions[3:] if preferred is None else preferred, float)
        # Coordinates without a preferred value (wheel angles in q, drake_mm/model/wheel_rolling.py).
        self._unposed = np.asarray(getattr(plant_model.constraint, "unposed_positions", ()), dtype=int)
        self._no_gradient = np.zeros(plant_model.constraint.num_actuators)

    def damping(self, B) -> float:
        """λ² of the damped least-squares inverse for this B (0 away from singularities)."""
        B = np.asarray(B, float)
        G = kernels.gram(B)
        return kernels.damping_from_gram(G, kernels.cholesky(G)[1], B, self.threshold, self.max_damping)

    def task_acceleration(self, values, ref) -> np.ndarray:
        """w = r̈_d + K1 ė + K0 e − Ḃη: what B a must equal (eq. 10-11)."""
        return kernels.task_acceleration(ref, values.r, self.task_code, values.B, values.Bdot_eta, values.eta,
                                         self.gains)

    def null_space_motion(self, values, gradient=None, gain=None, damping=None) -> np.ndarray:
        """z = gain ∇_η w − damping η (∇_η = Sᵀ ∇_q; the posture's inside `kernels.null_space_motion`;
        `gradient`: a given ∇_η w, the manipulability's)."""
        return kernels.null_space_motion(self.objective_code, self.null_gain if gain is None else float(gain),
                                         self.null_damping if damping is None else float(damping), values.eta,
                                         self.posture_q(values.q), values.S, self.preferred,
                                         self._no_gradient if gradient is None else gradient)

    def posture_q(self, q):
        """q as the posture objective sees it: unposed coordinates at their preferred value (no pull)."""
        if self._unposed.size == 0:
            return q
        q = q.copy()
        q[self._unposed] = self.preferred[self._unposed - 3]
        return q

    def acceleration(self, values, ref, z, velocity_limits, time_constant) -> np.ndarray:
        """a = B⁺w + N z (the damped inverse near a singularity), bounded by the velocity damper."""
        return kernels.resolved_acceleration(ref, values.r, self.task_code, values.B, values.Bdot_eta, values.eta, z,
                                             self.gains, self.threshold, self.max_damping, velocity_limits,
                                             time_constant)


class ReducedInverseDynamicsController(LeafSystemWithoutContinuousState):
    """eq. 9, the inverse dynamics of the reduced model (eq. 8): inputs `reduced_state` (q, η)
    (or the shared `model_at_state`) and `desired_acceleration` a = η̇_d; output `actuation`
    τ = (SᵀS)⁻¹(m + M a), so that η̇ = a.

    Not Drake's InverseDynamicsController (a PID on (q, v) through τ = M(q) v̇_d + C(q, v) v − τ_g(q)): here
    the state is (q, η), the acceleration is η̇ with η the n − k actuator velocities, and τ
    drives S τ. Computed as (SᵀS)⁻¹Sᵀ(D q̈_d + h) with q̈_d = Ṡη + S a, which is the same
    thing (m + M a = Sᵀ(D Ṡη + h + D S a)) without forming M and m.
    """

    def __init__(self, plant, plant_model: PlantModel, torque_limits=None):
        """Args:
            torque_limits: optional |τ_i| bounds; τ is clipped to them (exact cancellation is then lost)."""
        super().__init__()
        self._orthonormal = bool(plant_model.constraint.orthonormal_columns)
        self._limits = np.zeros(0) if torque_limits is None else np.asarray(torque_limits, float)
        self._model = ModelAtStateInput(self, plant, plant_model)
        self._accel = self.DeclareVectorInputPort(name="desired_acceleration", size=plant_model.constraint.num_actuators)
        self.DeclareVectorOutputPort("actuation", plant_model.constraint.num_actuators, self._calc)

    def _calc(self, context, output):
        v = self._model.eval(context)
        try:
            tau = kernels.inverse_dynamics(v.D, v.h, v.S, v.Sdot_eta, input_vector(self._accel, context),
                                           self._orthonormal, self._limits)
        except FloatingPointError:
            raise RuntimeError(f"the actuation τ became non-finite at t = {context.get_time():.6g} s") from None
        output.SetFromVector(tau)


class ResolvedAccelerationController(LeafSystemWithoutContinuousState):
    """eq. 10-11: inputs `reduced_state` (q, η) (or the shared `model_at_state`) and
    `task_reference` (r_d, ṙ_d, r̈_d); output `desired_acceleration` a
    (= η̇ once the inner loop cancels the dynamics)."""

    # Velocity limits act as a damper: a is bounded so that η would reach its
    # limit in this time (s), never beyond it.
    VELOCITY_LIMIT_TIME_CONSTANT = kernels.VELOCITY_LIMIT_TIME_CONSTANT

    def __init__(self, plant, plant_model: PlantModel, config: ControllerConfig, initial_positions,
                 velocity_limits=None):
        super().__init__()
        n, m, p = plant_model.n, plant_model.constraint.num_actuators, plant_model.task_size
        self._n, self._m, self._p = n, m, p
        self._plant_model = plant_model
        self._constraint = plant_model.constraint
        self._law = ResolvedAccelerationLaw(plant_model, config, initial_positions)
        self._manipulability = config.null_space.objective == "manipulability"
        self._velocity_limits = np.zeros(0) if velocity_limits is None else np.asarray(velocity_limits, float)
        self._model = ModelAtStateInput(self, plant, plant_model)
        self._reference = self.DeclareVectorInputPort(name="task_reference", size=3 * p)
        if self._manipulability:
            # Exact ∇w through AutoDiff of the same plant, kept in its own cache entry.
            self._ad_plant_model = PlantModel(plant.ToAutoDiffXd(), plant_model.handles, plant_model.description)
            self._ad_context = declare_plant_context_cache(
                self, self._ad_plant_model.plant, [self.all_input_ports_ticket()], self._set_ad_positions)
        self.DeclareVectorOutputPort("desired_acceleration", m, self._calc)

    def _set_ad_positions(self, context, ad_context):
        q = self._model.eval(context).q
        self._ad_plant_model.plant.SetPositions(ad_context, InitializeAutoDiff(q)[:, 0])

    def damping(self, B) -> float:
        """λ² of the damped least-squares inverse for this B (0 away from singularities)."""
        return self._law.damping(B)

    def damped_inverse(self, B):
        """(B#, N, λ²): damped least-squares inverse, null-space projector, damping used."""
        lam2 = self.damping(B)
        B_sharp, N = kernels.damped_inverse(np.asarray(B, float), lam2)
        return B_sharp, N, lam2

    def null_space_motion(self, context, values=None, gain=None, damping=None) -> np.ndarray:
        """z = gain ∇_η w − damping η, what `desired_acceleration` adds in the null space of B:
        the objective w's gradient (δq = S δη, so ∇_η = Sᵀ ∇_q; the posture's inside
        `kernels.null_space_motion`, manipulability's through AutoDiff) minus a damping of η.

        Args:
            context: this system's context (read only for the manipulability objective).
            values: the ModelAtState to use (default: the one at `context`).
            gain, damping: default the scenario's `controller.null_space.gain` and `damping`.
        """
        v = self._model.eval(context) if values is None else values
        gradient = self._manipulability_gradient(context, v) if self._manipulability else None
        return self._law.null_space_motion(v, gradient, gain, damping)

    def null_space_gradient(self, context, values=None) -> np.ndarray:
        """∇_η of the objective w: `null_space_motion` with gain 1 and no damping (zeros for none)."""
        return self.null_space_motion(context, values, gain=1.0, damping=0.0)

    def _manipulability_gradient(self, context, values) -> np.ndarray:
        """∇_η √det(BBᵀ), exact through AutoDiff of B(q)."""
        B = values.B
        ad = self._ad_context.Eval(context)
        q_ad = self._ad_plant_model.plant.GetPositions(ad)
        B_ad = self._ad_plant_model.task_jacobian(ad) @ self._constraint.configuration_kinematics(q_ad)
        # Constant entries (the yaw row, S's ones) are plain floats: zero gradient.
        dB = np.array([[b.derivatives() if hasattr(b, "derivatives") else np.zeros(self._n)
                        for b in row] for row in B_ad])   # p × m × n
        G = B @ B.T
        G_inv = np.linalg.inv(G)
        w = np.sqrt(max(np.linalg.det(G), 0.0))
        grad_q = np.zeros(self._n)
        for i in range(self._n):
            dG = dB[:, :, i] @ B.T + B @ dB[:, :, i].T
            grad_q[i] = 0.5 * w * np.trace(G_inv @ dG)   # ∂√det G = ½ √det G tr(G⁻¹ ∂G)
        return values.S.T @ grad_q

    def _calc(self, context, output):
        v = self._model.eval(context)
        ref = input_vector(self._reference, context)
        output.SetFromVector(self._law.acceleration(v, ref, self.null_space_motion(context, v), self._velocity_limits,
                                                    self.VELOCITY_LIMIT_TIME_CONSTANT))

