"""The physics a station simulates, one dataclass per formulation: `Projection`, `Reduced`, `Contact`.

The scenario names its formulation with a string (`formulation: reduced`); `formulation_of`
turns it into one of these once, and from then on code dispatches on the type (as drake's
hardware_sim does with its `model_drivers`), never on the string. Each variant knows how to add
its plant to a station's builder, how to write q0 and η0 into a context, and whether it is
discrete.

projection:  MultibodyPlant (continuous) + ConstraintProjection (λ of eq. 12, with Baumgarte's γ),
             the evaluator fed with the plant's (q, q̇).
reduced:     ReducedOrderPlant (eq. 8, state (q, η)) whose q drives MultibodyPositionToGeometryPose,
             so SceneGraph sees it as it would a MultibodyPlant.
contact:     a discrete contact plant (systems/contact_plant.py): ContactStateConverter gives the
             controllers the planar (q, q̇), WheelTorqueMapper turns their τ into wheel and arm torques.

With model mismatch the simulated plant (and the projection or the reduced plant, which are
physics) is built from the perturbed description; the evaluator and the controllers use a
standalone plant of the nominal one, fed with the simulated state.
"""

import dataclasses
import typing

from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import Context, DiagramBuilder, InputPort, OutputPort, System
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from drake_mm.description.types import RobotDescription
from drake_mm.model.plant_builder import add_robot
from drake_mm.model.plant_model import PlantModel
from drake_mm.scenario.config import Scenario
from drake_mm.scenario.contact_config import ContactConfig
from drake_mm.systems.contact_plant import (ContactHandles, ContactStateConverter, WheelTorqueMapper,
                                            build_contact_plant, initial_contact_state)
from drake_mm.systems.model_at_state import ModelAtStateEvaluator
from drake_mm.systems.projection import ConstraintProjection
from drake_mm.systems.reduced_plant import ReducedOrderPlant


class Physics(typing.NamedTuple):
    """What a formulation added to a station's builder, as the station exports it."""
    plant: MultibodyPlant          # the simulated plant (reduced: a model driving the geometry, not in the diagram)
    plant_model: PlantModel              # its model (contact: of the simulated robot's planar model)
    controller_plant: MultibodyPlant   # the controllers' model: `plant` itself, or a standalone nominal plant
    controller_plant_model: PlantModel
    evaluator: ModelAtStateEvaluator   # the controllers' model values, once per state
    plant_state: OutputPort        # the simulated (q, q̇) the runner logs (contact: the planar one)
    actuation: InputPort           # τ, the m actuator forces along η (eq. 8)
    scene_graph: SceneGraph
    system: System                 # ConstraintProjection, ReducedOrderPlant or WheelTorqueMapper
    slip: dict[str, OutputPort]    # contact: wheel_lateral_slip, wheel_longitudinal_slip; else empty
    contact: ContactHandles | None = None


@dataclasses.dataclass(frozen=True)
class Projection:
    """A continuous MultibodyPlant held on Aᵀq̇ = 0 by ConstraintProjection's λ (eq. 12)."""
    stabilization: float = 20.0     # γ of the drift correction, 1/s (0 disables)
    velocity_projection: bool = True   # ConstraintProjection's per-step drift correction (systems/projection.py)
    discrete: typing.ClassVar[bool] = False

    def add_physics(self, builder: DiagramBuilder, description: RobotDescription,
                    true_description: RobotDescription) -> Physics:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        plant_model = finalized_plant_model(plant, true_description)
        controller_plant, controller_plant_model = _controller_model(plant, plant_model, description, true_description)
        evaluator = _add_evaluator(builder, controller_plant, controller_plant_model, "plant")
        projection = builder.AddSystem(ConstraintProjection(plant, plant_model, self.stabilization, self.velocity_projection))
        projection.set_name("constraint_projection")
        builder.Connect(plant.get_state_output_port(), projection.GetInputPort("state"))
        builder.Connect(projection.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port())
        builder.Connect(plant.get_state_output_port(), evaluator.GetInputPort("state"))
        if controller_plant is plant:   # the evaluator's values are the projection's own: share them
            builder.Connect(evaluator.GetOutputPort("model_at_state"), projection.GetInputPort("model_at_state"))
        return Physics(plant, plant_model, controller_plant, controller_plant_model, evaluator, plant.get_state_output_port(),
                       projection.GetInputPort("actuation"), scene_graph, projection, {})

    def set_initial_state(self, physics: Physics, context: Context, q0, eta0) -> None:
        """q0 and q̇0 = S(q0) η0 into the plant's context (any context of a diagram holding it)."""
        plant_context = physics.plant.GetMyMutableContextFromRoot(context)
        physics.plant.SetPositions(plant_context, q0)
        physics.plant.SetVelocities(plant_context, physics.plant_model.constraint.configuration_kinematics(q0) @ eta0)


@dataclasses.dataclass(frozen=True)
class Reduced:
    """The reduced dynamics M η̇ + m = SᵀSτ (eq. 8) integrated in (q, η): Aᵀq̇ = 0 by construction."""
    discrete: typing.ClassVar[bool] = False

    def add_physics(self, builder: DiagramBuilder, description: RobotDescription,
                    true_description: RobotDescription) -> Physics:
        scene_graph = builder.AddSystem(SceneGraph())
        scene_graph.set_name("scene_graph")
        plant = MultibodyPlant(time_step=0.0)   # not in the diagram: a model and a geometry source
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        plant_model = finalized_plant_model(plant, true_description)
        controller_plant, controller_plant_model = _controller_model(plant, plant_model, description, true_description)
        evaluator = _add_evaluator(builder, controller_plant, controller_plant_model, "reduced")
        reduced = builder.AddSystem(ReducedOrderPlant(plant, plant_model))
        reduced.set_name("reduced_plant")
        to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
        to_pose.set_name("positions_to_poses")
        builder.Connect(reduced.GetOutputPort("positions"), to_pose.get_input_port())
        builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
        builder.Connect(reduced.GetOutputPort("state"), evaluator.GetInputPort("state"))
        if controller_plant is plant:
            builder.Connect(evaluator.GetOutputPort("model_at_state"), reduced.GetInputPort("model_at_state"))
        return Physics(plant, plant_model, controller_plant, controller_plant_model, evaluator,
                       reduced.GetOutputPort("plant_state"), reduced.GetInputPort("actuation"), scene_graph,
                       reduced, {})

    def set_initial_state(self, physics: Physics, context: Context, q0, eta0) -> None:
        """(q0, η0): the reduced plant's state itself."""
        reduced = physics.system
        reduced.set_initial_state(reduced.GetMyMutableContextFromRoot(context), q0, eta0)


@dataclasses.dataclass(frozen=True)
class Contact:
    """Wheels on a floor with friction: a discrete MultibodyPlant with contact (systems/contact_plant.py)."""
    config: ContactConfig = dataclasses.field(default_factory=ContactConfig)
    discrete: typing.ClassVar[bool] = True
    # Rolling is the floor's job here: nothing to measure against Aᵀq̇ = 0 in the plant's own state.

    def add_physics(self, builder: DiagramBuilder, description: RobotDescription,
                    true_description: RobotDescription) -> Physics:
        """The controllers always get a standalone planar plant of the nominal robot; `plant_model` is the
        simulated robot's planar model and `plant_state` its planar state."""
        plant, scene_graph, handles = build_contact_plant(builder, true_description, self.config)
        controller_plant = MultibodyPlant(time_step=0.0)
        controller_plant_model = finalized_plant_model(controller_plant, description)
        plant_model = controller_plant_model if true_description is description else \
            finalized_plant_model(MultibodyPlant(time_step=0.0), true_description)
        converter = builder.AddSystem(ContactStateConverter(handles))
        converter.set_name("contact_state_converter")
        mapper = builder.AddSystem(WheelTorqueMapper(handles, self.config))
        mapper.set_name("wheel_torque_mapper")
        evaluator = _add_evaluator(builder, controller_plant, controller_plant_model, "plant")
        for system in (converter, mapper):
            builder.Connect(plant.get_state_output_port(), system.GetInputPort("contact_state"))
        builder.Connect(converter.GetOutputPort("state"), evaluator.GetInputPort("state"))
        builder.Connect(mapper.GetOutputPort("actuation"), plant.get_actuation_input_port())
        slip = {f"wheel_{k}": converter.GetOutputPort(k) for k in ("lateral_slip", "longitudinal_slip")}
        return Physics(plant, plant_model, controller_plant, controller_plant_model, evaluator, converter.GetOutputPort("state"),
                       mapper.GetInputPort("generalized_force"), scene_graph, mapper, slip, handles)

    def set_initial_state(self, physics: Physics, context: Context, q0, eta0) -> None:
        """The base resting on the floor at the planar q0, the wheels turning as rolling at η0 needs."""
        q, v = initial_contact_state(physics.contact, q0, eta0)
        plant_context = physics.plant.GetMyMutableContextFromRoot(context)
        physics.plant.SetPositions(plant_context, q)
        physics.plant.SetVelocities(plant_context, v)


Formulation = Projection | Reduced | Contact


def formulation_of(scenario: Scenario) -> Formulation:
    """The scenario's `formulation` string as its variant: the one place that reads the string."""
    if scenario.formulation == "projection":
        return Projection(scenario.constraint_stabilization, scenario.velocity_projection)
    if scenario.formulation == "reduced":
        return Reduced()
    if scenario.formulation == "contact":
        return Contact(scenario.contact)
    raise ValueError(f"formulation: {scenario.formulation!r} is not one of projection, reduced, contact; "
                     "set formulation to one of them")


def finalized_plant_model(plant: MultibodyPlant, description: RobotDescription) -> PlantModel:
    """Adds the robot to `plant`, finalizes it and returns its PlantModel."""
    handles = add_robot(plant, description)
    plant.Finalize()
    return PlantModel(plant, handles, description)


def _controller_model(plant, plant_model, description, true_description):
    """The controllers' (plant, plant_model): the simulated ones, or with mismatch a standalone plant
    (not in the diagram) of the nominal description."""
    if true_description is description:
        return plant, plant_model
    controller_plant = MultibodyPlant(time_step=0.0)
    return controller_plant, finalized_plant_model(controller_plant, description)


def _add_evaluator(builder, plant, plant_model, state_kind) -> ModelAtStateEvaluator:
    evaluator = builder.AddSystem(ModelAtStateEvaluator(plant, plant_model, state_kind))
    evaluator.set_name("model_evaluator")
    return evaluator
