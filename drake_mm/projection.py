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
from pydrake.systems.framework import LeafSystem

from drake_mm.model import ModelTerms
from drake_mm.plant_cache import declare_plant_context_cache


class ConstraintProjection(LeafSystem):
    """Input ports `state` (q, q̇) and `actuation` τ; output `generalized_force`."""

    def __init__(self, plant, terms: ModelTerms, stabilization: float = 20.0):
        super().__init__()
        n = terms.n
        self._n = n
        self._terms = terms
        self._constraint = terms.constraint
        self._gamma = float(stabilization)
        self._state = self.DeclareVectorInputPort(name="state", size=2 * n)
        self._actuation = self.DeclareVectorInputPort(name="actuation", size=terms.constraint.num_actuators)
        self._plant_context = declare_plant_context_cache(
            self, plant, [self.input_port_ticket(self._state.get_index())],
            lambda ctx, pc: plant.SetPositionsAndVelocities(pc, self._state.Eval(ctx)))
        self.DeclareVectorOutputPort("generalized_force", n, self._calc_force)

    def constraint_force(self, q, qdot, D, h, tau):
        """S τ + A λ for the given state, D and h = C q̇ + g."""
        c = self._constraint
        S = c.configuration_kinematics(q)
        f = S @ tau
        if c.num_constraints == 0:
            return f
        A = c.constraint_matrix(q)
        L = np.linalg.cholesky(D)
        Dinv_A = np.linalg.solve(L.T, np.linalg.solve(L, A))
        Dinv_f = np.linalg.solve(L.T, np.linalg.solve(L, f - h))
        rhs = -c.constraint_rate_term(q, qdot) - self._gamma * (A.T @ qdot) - A.T @ Dinv_f
        lam = np.linalg.solve(A.T @ Dinv_A, rhs)
        return f + A @ lam

    def _calc_force(self, context, output):
        x = self._state.Eval(context)
        q, qdot = x[:self._n], x[self._n:]
        pc = self._plant_context.Eval(context)
        D = self._terms.mass_matrix(pc)
        h = self._terms.coriolis(pc) + self._terms.gravity(pc)
        output.SetFromVector(self.constraint_force(q, qdot, D, h, self._actuation.Eval(context)))


class ActuatorVelocityEstimator(LeafSystem):
    """Plant state (q, q̇) → estimated state (q, η), η the actuator velocities."""

    def __init__(self, terms: ModelTerms):
        super().__init__()
        n, m = terms.n, terms.constraint.num_actuators
        self._n = n
        self._constraint = terms.constraint
        self._state = self.DeclareVectorInputPort(name="state", size=2 * n)
        self.DeclareVectorOutputPort("estimated_state", n + m, self._calc)

    def _calc(self, context, output):
        x = self._state.Eval(context)
        q = x[:self._n]
        output.SetFromVector(np.concatenate([q, self._constraint.actuator_velocities(q, x[self._n:])]))
