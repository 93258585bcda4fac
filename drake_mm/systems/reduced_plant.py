"""The reduced-order plant of eq. 8 as a LeafSystem: state (q, η).

    q̇ = S(q) η,    M(q) η̇ = SᵀS τ − m(q, η)

q̇ = S η holds by construction, so Aᵀq̇ = 0 exactly. D, C, g come from the
same MultibodyPlant as the projection formulation (through `PlantModel`).
The `positions` output drives Drake's MultibodyPositionToGeometryPose so the
robot shows in Meshcat like the MultibodyPlant does.
"""

import numpy as np
from pydrake.systems.framework import ContinuousStateIndex, LeafSystem

from drake_mm import kernels
from drake_mm.systems.leaf_system import input_vector
from drake_mm.systems.model_at_state import placeholder
from drake_mm.model.plant_model import PlantModel
from drake_mm.systems.plant_cache import declare_plant_context_cache


class ReducedOrderPlant(LeafSystem):
    """Input `actuation` τ; outputs `state` (q, η), `plant_state` (q, Sη), `positions` q."""

    def __init__(self, plant, plant_model: PlantModel):
        super().__init__()
        n, m = plant_model.n, plant_model.constraint.num_actuators
        self._n, self._m = n, m
        self._plant_model = plant_model
        self._constraint = plant_model.constraint
        self.DeclareContinuousState(n + m)   # x = (q, η); q̇ ≠ η, so no second-order structure
        self._actuation = self.DeclareVectorInputPort(name="actuation", size=m)
        # Optional: the ModelAtStateEvaluator's values at this plant's own state (saves recomputing D, h).
        self._shared = self.DeclareAbstractInputPort("model_at_state", placeholder())
        self._plant_context = declare_plant_context_cache(
            self, plant, [self.xc_ticket()], self._set_plant_state)
        # The continuous state itself: a C++ output (no Python call when the evaluator reads it).
        self.DeclareStateOutputPort("state", ContinuousStateIndex(0))
        self.DeclareVectorOutputPort("plant_state", 2 * n, self._calc_plant_state, {self.xc_ticket()})
        self.DeclareVectorOutputPort("positions", n, self._calc_positions, {self.xc_ticket()})

    def _split(self, context):
        x = context.get_continuous_state_vector().CopyToVector()
        return x[:self._n], x[self._n:]

    def _set_plant_state(self, context, plant_context):
        q, eta = self._split(context)
        plant = self._plant_model.plant
        plant.SetPositions(plant_context, q)
        plant.SetVelocities(plant_context, self._constraint.configuration_velocities(q, eta))

    def set_initial_state(self, context, q0, eta0):
        context.SetContinuousState(np.concatenate([q0, eta0]))

    def _values(self, context):
        """The model at this plant's state: the shared `model_at_state` when connected, else its own."""
        if self._shared.HasValue(context):
            return self._shared.Eval(context).values
        q, eta = self._split(context)
        qdot = self._constraint.configuration_velocities(q, eta)
        return self._plant_model.evaluate(self._plant_context.Eval(context), q, qdot, eta)

    def reduced_dynamics(self, context):
        """(M, m, SᵀS) at the current state, from the shared `model_at_state` when connected."""
        values = self._values(context)
        M, m = values.reduced()
        return M, m, values.S.T @ values.S

    def DoCalcTimeDerivatives(self, context, derivatives):
        v = self._values(context)
        derivatives.get_mutable_vector().SetFromVector(
            kernels.reduced_derivatives(v.D, v.h, v.S, v.Sdot_eta, v.eta, input_vector(self._actuation, context)))

    def _calc_plant_state(self, context, output):
        q, eta = self._split(context)
        output.SetFromVector(np.concatenate([q, self._constraint.configuration_velocities(q, eta)]))

    def _calc_positions(self, context, output):
        output.SetFromVector(self._split(context)[0])
