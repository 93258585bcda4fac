"""The wheels as a force on the MultibodyPlant: actuation τ → generalized force S τ + A λ.

The MultibodyPlant (PlanarJoint base) knows nothing of the wheels; they enter through its
applied generalized-force input, so the plant, its integrators and its visualization are
Drake's own, unchanged. Eq. 7 is D q̈ + C q̇ + g = A λ + S τ: this system adds A λ, the
constraint force, with λ (one multiplier per column of A) chosen so that the plant's
acceleration keeps Aᵀq̇ = 0, with drift correction:

    Aᵀq̈ + Ȧᵀq̇ = −γ Aᵀq̇ − ρ,    q̈ = D⁻¹(S τ + A λ − C q̇ − g)
    ⇒ (Aᵀ D⁻¹ A) λ = −Ȧᵀq̇ − ρ − γ Aᵀq̇ − Aᵀ D⁻¹ (S τ − C q̇ − g).

γ Aᵀq̇ is Baumgarte's term. It cannot undo what the integrator adds within a step (Aᵀq̇ is
not a linear invariant, so no Runge-Kutta step keeps it), and raising γ makes the system stiff
for an explicit integrator (measured: γ = 100 takes ~1.5x the steps and drifts more). ρ is the
per-step drift correction (`drift_correction`): at the start of every integrator step (a
per-step discrete update, so it adds no step and no event time) this system reads the drift
r = Aᵀq̇ the last step left and holds ρ = γ r / (e^{γ ĥ} − 1) (r / ĥ for γ = 0) for the step,
the rate that takes the residual from r to 0 in ĥ, the expected step length. Because λ
enters through D⁻¹A, the correction of q̇ is the mass-weighted one: the consistent velocity
closest in kinetic energy, spread over a step instead of a jump. ĥ is the longer of the two
previous steps: a short step (truncated at an AdvanceTo boundary) would otherwise make ρ too
large for the normal step after it, and a correction that falls short only leaves what
Baumgarte's term then damps.

The output depends on τ (direct feedthrough) and on the plant state, which
the plant outputs without feedthrough from its applied-force input, so wiring
it into the plant's `applied_generalized_force` input makes no algebraic loop.
"""

import math

import numpy as np
from pydrake.systems.framework import EventStatus

from drake_mm import kernels
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState, input_vector
from drake_mm.systems.model_at_state import ModelAtStateInput
from drake_mm.model.plant_model import PlantModel


_NO_DRIFT_RATE = np.zeros(0)   # kernels.constraint_force's "no ρ"


class ConstraintProjection(LeafSystemWithoutContinuousState):
    """Input ports `state` (q, q̇) (or the shared `model_at_state`) and `actuation` τ;
    output `generalized_force` S τ + A λ, the actuation plus the constraint force (eq. 7).

    With `drift_correction` (and k > 0 constraints) it has discrete state: `drift_rate` ρ (k) and
    `step_starts` (the start times of the last two steps, NaN before the first), updated at the
    start of every step (module docstring).
    """

    def __init__(self, plant, plant_model: PlantModel, stabilization: float = 20.0, drift_correction: bool = True):
        super().__init__()
        self._constraint = plant_model.constraint
        self._gamma = float(stabilization)
        self._compiled = hasattr(plant_model.constraint, "code")   # a built-in base kind: drake_mm.kernels
        self._model = ModelAtStateInput(self, plant, plant_model, port_name="state", kind="plant")
        self._actuation = self.DeclareVectorInputPort(name="actuation", size=plant_model.constraint.num_actuators)
        self.DeclareVectorOutputPort("generalized_force", plant_model.n, self._calc_force)
        k = plant_model.constraint.num_constraints
        self._corrects = drift_correction and k > 0
        if self._corrects:
            self._rate = self.DeclareDiscreteState(k)
            self._step_starts = self.DeclareDiscreteState(np.full(2, math.nan))
            self.DeclarePerStepDiscreteUpdateEvent(self._update_drift_rate)

    def drift_rate(self, context) -> np.ndarray:
        """ρ, the drift correction held for the current step (zeros without drift correction)."""
        if not self._corrects:
            return np.zeros(self._constraint.num_constraints)
        return context.get_discrete_state(self._rate).value()

    def constraint_force(self, q, qdot, D, h, tau, rho=None):
        """S τ + A λ for the given state, D, h = C q̇ + g and drift rate ρ (None: 0): λ from the
        module doc's equation."""
        c = self._constraint
        if self._compiled:
            return kernels.constraint_force(c.code, c.wheelbase, self._gamma, q, qdot, D, h, tau,
                                            _NO_DRIFT_RATE if rho is None else rho)
        # A custom constraint: its Python A(q), S(q), Ȧᵀq̇ in the same formula.
        qdot = np.asarray(qdot, float)
        rate = c.constraint_rate_term(q, qdot)
        return kernels.constraint_force_from(c.configuration_kinematics(q), c.constraint_matrix(q),
                                             rate if rho is None else rate + rho, self._gamma, qdot, D, h, tau)

    def _calc_force(self, context, output):
        v = self._model.eval(context)
        tau = input_vector(self._actuation, context)
        # ρ as the discrete state's read-only view (no copy); one kernel call for a built-in kind.
        rho = context.get_discrete_state(self._rate).get_value() if self._corrects else None
        output.SetFromVector(self.constraint_force(v.q, v.qdot, v.D, v.h, tau, rho))

    def _update_drift_rate(self, context, discrete_state):
        """At a step's start: ρ from the drift the last step left and the expected step length."""
        t = context.get_time()
        previous, before = context.get_discrete_state(self._step_starts).value()
        expected = t - previous   # NaN at the first step
        if not math.isnan(before):   # there was a step before the last one
            expected = max(expected, previous - before)
        rho = np.zeros(self._constraint.num_constraints)
        if expected > 0:   # NaN (the first step) or 0 (a repeated update at one time): no estimate
            # Aᵀq̇ from the state alone: the model at the state (D, J, ...) would be a whole
            # evaluation here, repeated by the step's first stage (this update invalidates it).
            x = input_vector(self._model.state, context).copy()
            n = x.size // 2
            residual = self._constraint.constraint_matrix(x[:n]).T @ x[n:]
            g = self._gamma
            rho = residual * (g / math.expm1(g * expected) if g > 0 else 1.0 / expected)
        discrete_state.get_mutable_vector(self._rate).SetFromVector(rho)
        if t != previous:
            discrete_state.get_mutable_vector(self._step_starts).SetFromVector([t, previous])
        return EventStatus.Succeeded()
