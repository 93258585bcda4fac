"""The wheels as a force on the MultibodyPlant: actuation τ → generalized force S τ + A λ.

The MultibodyPlant (PlanarJoint base) knows nothing of the wheels; they enter through its
applied generalized-force input, so the plant, its integrators and its visualization are
Drake's own, unchanged. Eq. 7 is D q̈ + C q̇ + g = A λ + S τ: this system adds A λ, the
constraint force, with λ (one multiplier per column of A) chosen so that the plant's
acceleration keeps Aᵀq̇ = 0, with Baumgarte-style drift correction:

    Aᵀq̈ + Ȧᵀq̇ = −γ Aᵀq̇,    q̈ = D⁻¹(S τ + A λ − C q̇ − g)
    ⇒ (Aᵀ D⁻¹ A) λ = −Ȧᵀq̇ − γ Aᵀq̇ − Aᵀ D⁻¹ (S τ − C q̇ − g).

The output depends on τ (direct feedthrough) and on the plant state, which
the plant outputs without feedthrough from its applied-force input, so wiring
it into the plant's `applied_generalized_force` input makes no algebraic loop.
"""

import numpy as np

from drake_mm import kernels
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState, input_vector
from drake_mm.systems.model_at_state import ModelAtStateInput
from drake_mm.model.plant_model import PlantModel


class ConstraintProjection(LeafSystemWithoutContinuousState):
    """Input ports `state` (q, q̇) (or the shared `model_at_state`) and `actuation` τ;
    output `generalized_force` S τ + A λ, the actuation plus the constraint force (eq. 7)."""

    def __init__(self, plant, terms: PlantModel, stabilization: float = 20.0):
        super().__init__()
        self._constraint = terms.constraint
        self._gamma = float(stabilization)
        self._compiled = hasattr(terms.constraint, "code")   # a built-in base kind: drake_mm.kernels
        self._model = ModelAtStateInput(self, plant, terms, port_name="state", kind="plant")
        self._actuation = self.DeclareVectorInputPort(name="actuation", size=terms.constraint.num_actuators)
        self.DeclareVectorOutputPort("generalized_force", terms.n, self._calc_force)

    def constraint_force(self, q, qdot, D, h, tau):
        """S τ + A λ for the given state, D and h = C q̇ + g: λ from the module doc's equation."""
        c = self._constraint
        if self._compiled:
            return kernels.constraint_force(c.code, c.wheelbase, self._gamma, q, qdot, D, h, tau)
        # A custom constraint: its Python A(q), S(q), Ȧᵀq̇ in the same formula.
        return kernels.constraint_force_from(c.configuration_kinematics(q), c.constraint_matrix(q),
                                             c.constraint_rate_term(q, qdot), self._gamma, np.asarray(qdot, float),
                                             D, h, tau)

    def _calc_force(self, context, output):
        v = self._model.eval(context)
        tau = input_vector(self._actuation, context)
        if self._compiled:   # the hot path, without constraint_force's extra call
            c = self._constraint
            output.SetFromVector(kernels.constraint_force(c.code, c.wheelbase, self._gamma, v.q, v.qdot, v.D, v.h, tau))
        else:
            output.SetFromVector(self.constraint_force(v.q, v.qdot, v.D, v.h, tau))
