"""ModelAtStateEvaluator: the model at the current state, computed once and shared.

The RAC law needs r, B, Ḃη; inverse dynamics needs D, h, S, Ṡη; the constraint
projection needs D and h again. Rather than each system keeping a plant
context and recomputing them, this system evaluates `ModelAtState` once per
state; Drake caches its output port, so every consumer in the same derivative
evaluation reads the same object and the plant context is updated once.
`ModelAtStateInput` is a consumer's side: that shared port when connected, else its own.

Port names: `state` is a plant's state, (q, q̇) ("plant") or the reduced plant's (q, η)
("reduced"); `reduced_state` is always (q, η), the state the controllers work in (not
Drake's `estimated_state` (q, v): η has n − k entries, not n).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_mm import kernels
from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState, input_vector
from drake_mm.model.plant_model import ModelAtState, PlantModel

STATE_KINDS = ("plant", "reduced")
REDUCED_STATE = "reduced_state"   # the (q, η) port of the evaluator and the controllers


class _NotComputed:
    """What an abstract `model_at_state` value holds before its first calculation."""


def placeholder() -> AbstractValue:
    return AbstractValue.Make(_NotComputed())


def split_state(plant_model: PlantModel, x, kind: str):
    """(q, q̇, η) from a plant state (q, q̇) or a reduced state (q, η)."""
    n, c = plant_model.n, plant_model.constraint
    q = x[:n]
    if kind == "reduced":
        eta = x[n:]
        return q, c.configuration_velocities(q, eta), eta
    qdot = x[n:]
    return q, qdot, c.actuator_velocities(q, qdot)


def state_size(plant_model: PlantModel, kind: str) -> int:
    return plant_model.n + (plant_model.constraint.num_actuators if kind == "reduced" else plant_model.n)


class _ModelSlot:
    """Per-context storage behind a `model_at_state` value: its own plant context
    and the last ModelAtState. Drake clones (deep-copies) it for every context,
    so writing into it inside a calc is as safe as any cache entry."""

    def __init__(self, plant):
        self.plant_context = plant.CreateDefaultContext()
        self.values = None


class _ModelFromState:
    """Computes ModelAtState from a state port into a `_ModelSlot` (one plant context update)."""

    def __init__(self, system: LeafSystem, plant, plant_model: PlantModel, port, kind: str):
        if kind not in STATE_KINDS:
            raise ValueError(f"state kind: expected one of {STATE_KINDS}, got {kind!r}")
        self._plant, self._plant_model, self._port, self._kind = plant, plant_model, port, kind
        self.ticket = system.input_port_ticket(port.get_index())

    def allocate(self) -> AbstractValue:
        return AbstractValue.Make(_ModelSlot(self._plant))

    def calc(self, context, abstract_value) -> None:
        slot = abstract_value.get_mutable_value()
        x = input_vector(self._port, context).copy()   # our own copy: q, q̇ in ModelAtState are views of it
        n = self._plant_model.n
        if self._kind == "plant":   # η = η(q̇) inside the model's kernel
            self._plant.SetPositionsAndVelocities(slot.plant_context, x)
            slot.values = self._plant_model.evaluate(slot.plant_context, x[:n], x[n:])
            return
        c = self._plant_model.constraint
        if hasattr(c, "code"):   # a built-in base kind: (q, S η) in one kernel call
            plant_x = kernels.plant_state(c.code, c.wheelbase, x, n)
            self._plant.SetPositionsAndVelocities(slot.plant_context, plant_x)
            slot.values = self._plant_model.evaluate(slot.plant_context, plant_x[:n], plant_x[n:], x[n:])
            return
        q, qdot, eta = split_state(self._plant_model, x, self._kind)
        self._plant.SetPositions(slot.plant_context, q)
        self._plant.SetVelocities(slot.plant_context, qdot)
        slot.values = self._plant_model.evaluate(slot.plant_context, q, qdot, eta)


class ModelAtStateEvaluator(LeafSystemWithoutContinuousState):
    """Input `state`: (q, q̇) of the MultibodyPlant ("plant") or (q, η) of the
    reduced plant ("reduced"). Outputs `model_at_state` (ModelAtState),
    `reduced_state` (q, η) and `task_pose` r = f(q) (eq. 4), both read from it."""

    def __init__(self, plant, plant_model: PlantModel, state_kind: str = "plant"):
        super().__init__()
        state = self.DeclareVectorInputPort(name="state", size=state_size(plant_model, state_kind))
        model = _ModelFromState(self, plant, plant_model, state, state_kind)
        self._values = self.DeclareAbstractOutputPort(
            "model_at_state", model.allocate, model.calc, prerequisites_of_calc={model.ticket})
        self.DeclareVectorOutputPort(REDUCED_STATE, plant_model.n + plant_model.constraint.num_actuators,
                                     self._calc_reduced_state, {model.ticket})
        self.DeclareVectorOutputPort("task_pose", plant_model.task_size, self._calc_task_pose, {model.ticket})

    def _calc_reduced_state(self, context, output):
        values = self._values.Eval(context).values
        output.SetFromVector(np.concatenate([values.q, values.eta]))

    def _calc_task_pose(self, context, output):
        output.SetFromVector(self._values.Eval(context).values.r)


class ModelAtStateInput:
    """A consumer's view of the model: the shared `model_at_state` port when it is
    connected, else its own computation from its state port, so each system
    also works on its own, with fixed inputs.

    Args:
        port_name, kind: the state port it declares: "reduced_state" (q, η)
            with kind "reduced", or "state" (q, q̇) with kind "plant".
    """

    def __init__(self, system: LeafSystem, plant, plant_model: PlantModel, port_name=REDUCED_STATE, kind="reduced"):
        self.state = system.DeclareVectorInputPort(name=port_name, size=state_size(plant_model, kind))
        self.shared = system.DeclareAbstractInputPort("model_at_state", placeholder())
        model = _ModelFromState(system, plant, plant_model, self.state, kind)
        self._own = system.DeclareCacheEntry(
            description="own_model_at_state", value_producer=ValueProducer(allocate=model.allocate, calc=model.calc),
            prerequisites_of_calc={model.ticket})

    def eval(self, context) -> ModelAtState:
        if self.shared.HasValue(context):
            return self.shared.Eval(context).values
        return self._own.Eval(context).values
