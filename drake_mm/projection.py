"""The design card's plant interface: actuation τ → generalized force S τ + A λ.

The MultibodyPlant (PlanarJoint base) knows nothing of the wheels. This system
adds the constraint force A λ of eq. 7 with λ chosen so that the plant's
acceleration keeps Aᵀq̇ = 0, with Baumgarte-style drift correction:

    Aᵀq̈ + Ȧᵀq̇ = −γ Aᵀq̇,    q̈ = D⁻¹(S τ + A λ − C q̇ − g)
    ⇒ (Aᵀ D⁻¹ A) λ = −Ȧᵀq̇ − γ Aᵀq̇ − Aᵀ D⁻¹ (S τ − C q̇ − g).

The output depends on τ (direct feedthrough) and on the plant state, which
the plant outputs without feedthrough from its applied-force input, so wiring
it into the plant's `applied_generalized_force` input makes no algebraic loop.
"""

import numpy as np

from drake_mm.leaf_system import LeafSystemWithoutContinuousState
from drake_mm.model import ModelTerms
from drake_mm.model_evaluator import ModelValuesInput


class ConstraintProjection(LeafSystemWithoutContinuousState):
    """Input ports `state` (q, q̇) (or the shared `model_values`) and `actuation` τ;
    output `generalized_force` S τ + A λ."""

    def __init__(self, plant, terms: ModelTerms, stabilization: float = 20.0):
        super().__init__()
        self._constraint = terms.constraint
        self._gamma = float(stabilization)
        self._model = ModelValuesInput(self, plant, terms, port_name="state", kind="plant")
        self._actuation = self.DeclareVectorInputPort(name="actuation", size=terms.constraint.num_actuators)
        self.DeclareVectorOutputPort("generalized_force", terms.n, self._calc_force)

    def constraint_force(self, q, qdot, D, h, tau):
        """S τ + A λ for the given state, D and h = C q̇ + g."""
        c = self._constraint
        f = c.configuration_kinematics(q) @ tau
        if c.num_constraints == 0:
            return f
        A = c.constraint_matrix(q)
        k = A.shape[1]
        X = np.linalg.solve(D, np.column_stack([A, f - h]))   # D⁻¹A and D⁻¹(S τ − h) in one solve
        rhs = -c.constraint_rate_term(q, qdot) - self._gamma * (A.T @ qdot) - A.T @ X[:, k]
        if k == 1:
            return f + A[:, 0] * (rhs[0] / (A[:, 0] @ X[:, 0]))
        return f + A @ np.linalg.solve(A.T @ X[:, :k], rhs)

    def _calc_force(self, context, output):
        v = self._model.eval(context)
        output.SetFromVector(self.constraint_force(v.q, v.qdot, v.D, v.h, self._actuation.Eval(context)))
