"""ModelEvaluator: the model at the current state, computed once and shared.

The RAC law needs r, B, Ḃη; inverse dynamics needs D, h, S, Ṡη; the constraint
projection needs D and h again. Rather than each system keeping a plant
context and recomputing them, this system evaluates `ModelValues` once per
state; Drake caches its output port, so every consumer in the same derivative
evaluation reads the same object and the plant context is updated once.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_mm import kernels
from drake_mm.leaf_system import LeafSystemWithoutContinuousState, input_vector
from drake_mm.model import ModelTerms, ModelValues

STATE_KINDS = ("plant", "reduced")


class _NotComputed:
    """What an abstract `model_values` value holds before its first calculation."""


def placeholder() -> AbstractValue:
    return AbstractValue.Make(_NotComputed())


def split_state(terms: ModelTerms, x, kind: str):
    """(q, q̇, η) from a plant state (q, q̇) or a reduced state (q, η)."""
    n, c = terms.n, terms.constraint
    q = x[:n]
    if kind == "reduced":
        eta = x[n:]
        return q, c.configuration_velocities(q, eta), eta
    qdot = x[n:]
    return q, qdot, c.actuator_velocities(q, qdot)


def state_size(terms: ModelTerms, kind: str) -> int:
    return terms.n + (terms.constraint.num_actuators if kind == "reduced" else terms.n)


class _ModelSlot:
    """Per-context storage behind a `model_values` value: its own plant context
    and the last ModelValues. Drake clones (deep-copies) it for every context,
    so writing into it inside a calc is as safe as any cache entry."""

    def __init__(self, plant):
        self.plant_context = plant.CreateDefaultContext()
        self.values = None


class _ModelFromState:
    """Computes ModelValues from a state port into a `_ModelSlot` (one plant context update)."""

    def __init__(self, system: LeafSystem, plant, terms: ModelTerms, port, kind: str):
        if kind not in STATE_KINDS:
            raise ValueError(f"state kind: expected one of {STATE_KINDS}, got {kind!r}")
        self._plant, self._terms, self._port, self._kind = plant, terms, port, kind
        self.ticket = system.input_port_ticket(port.get_index())

    def allocate(self) -> AbstractValue:
        return AbstractValue.Make(_ModelSlot(self._plant))

    def calc(self, context, abstract_value) -> None:
        slot = abstract_value.get_mutable_value()
        x = input_vector(self._port, context).copy()   # our own copy: q, q̇ in ModelValues are views of it
        n = self._terms.n
        if self._kind == "plant":   # η = η(q̇) inside the model's kernel
            self._plant.SetPositionsAndVelocities(slot.plant_context, x)
            slot.values = self._terms.evaluate(slot.plant_context, x[:n], x[n:])
            return
        c = self._terms.constraint
        if hasattr(c, "code"):   # a built-in base kind: (q, S η) in one kernel call
            plant_x = kernels.plant_state(c.code, c.wheelbase, x, n)
            self._plant.SetPositionsAndVelocities(slot.plant_context, plant_x)
            slot.values = self._terms.evaluate(slot.plant_context, plant_x[:n], plant_x[n:], x[n:])
            return
        q, qdot, eta = split_state(self._terms, x, self._kind)
        self._plant.SetPositions(slot.plant_context, q)
        self._plant.SetVelocities(slot.plant_context, qdot)
        slot.values = self._terms.evaluate(slot.plant_context, q, qdot, eta)


class ModelEvaluator(LeafSystemWithoutContinuousState):
    """Input `state`: (q, q̇) of the MultibodyPlant ("plant") or (q, η) of the
    reduced plant ("reduced"). Outputs `model_values` (ModelValues) and
    `estimated_state` (q, η)."""

    def __init__(self, plant, terms: ModelTerms, state_kind: str = "plant"):
        super().__init__()
        state = self.DeclareVectorInputPort(name="state", size=state_size(terms, state_kind))
        model = _ModelFromState(self, plant, terms, state, state_kind)
        self._values = self.DeclareAbstractOutputPort(
            "model_values", model.allocate, model.calc, prerequisites_of_calc={model.ticket})
        self.DeclareVectorOutputPort("estimated_state", terms.n + terms.constraint.num_actuators,
                                     self._calc_estimated_state, {model.ticket})

    def _calc_estimated_state(self, context, output):
        values = self._values.Eval(context).values
        output.SetFromVector(np.concatenate([values.q, values.eta]))


class ModelValuesInput:
    """A consumer's view of the model: the shared `model_values` port when it is
    connected, else its own computation from its state port, so each system
    also works on its own, with fixed inputs.

    Args:
        port_name, kind: the state port it declares: "estimated_state" (q, η)
            with kind "reduced", or "state" (q, q̇) with kind "plant".
    """

    def __init__(self, system: LeafSystem, plant, terms: ModelTerms, port_name="estimated_state", kind="reduced"):
        self.state = system.DeclareVectorInputPort(name=port_name, size=state_size(terms, kind))
        self.shared = system.DeclareAbstractInputPort("model_values", placeholder())
        model = _ModelFromState(system, plant, terms, self.state, kind)
        self._own = system.DeclareCacheEntry(
            description="own_model_values", value_producer=ValueProducer(allocate=model.allocate, calc=model.calc),
            prerequisites_of_calc={model.ticket})

    def eval(self, context) -> ModelValues:
        if self.shared.HasValue(context):
            return self.shared.Eval(context).values
        return self._own.Eval(context).values
