"""The LeafSystems: the model at the state, shared; the constraint projection (eq. 7) and the
reduced plant (eq. 8); inverse dynamics (eq. 9) and the resolved-acceleration law (eq. 10-11);
the task hierarchy; task-space references; the contact plant's converters.
"""

from drake_mm.systems.model_at_state import ModelAtStateEvaluator, ModelAtStateInput
from drake_mm.systems.projection import ConstraintProjection
from drake_mm.systems.reduced_plant import ReducedOrderPlant
from drake_mm.systems.controllers import ReducedInverseDynamicsController, ResolvedAccelerationController
from drake_mm.systems.priority_controller import PriorityResolvedAccelerationController, priority_controller_factory
from drake_mm.systems.qp_controller import QpLimits, TaskSpaceQpController
from drake_mm.systems.references import TaskReferenceSource, line, quintic, waypoints

__all__ = [
    "ConstraintProjection", "ModelAtStateEvaluator", "ModelAtStateInput",
    "PriorityResolvedAccelerationController", "QpLimits", "ReducedInverseDynamicsController", "ReducedOrderPlant",
    "ResolvedAccelerationController", "TaskReferenceSource", "TaskSpaceQpController", "line",
    "priority_controller_factory", "quintic", "waypoints",
]
