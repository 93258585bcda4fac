"""Wires one scenario into one Drake diagram: physics, model evaluator, controllers, reference.

projection:  TrajectorySource ─► RAC ─► InverseDynamics ─► ConstraintProjection ─► MultibodyPlant
                                  ▲           ▲                      ▲                   │
                                  └───────────┴── (q, η) estimator ◄─┴──── plant state ◄─┘
reduced:     the same controllers around a ReducedOrderPlant (eq. 8), whose q drives
             MultibodyPositionToGeometryPose so SceneGraph/Meshcat show it the same way.
contact:     the same controllers (on a standalone planar plant of the nominal robot) around a
             discrete contact plant (systems/contact_plant.py): ContactStateConverter gives them the
             planar (q, q̇), WheelTorqueMapper turns their τ into wheel and arm torques.

With scenario.model_mismatch active, the simulated plant (and the projection or
the reduced plant, which are physics) is built from the perturbed description;
the ModelAtStateEvaluator and the controllers use a standalone controller plant of the
nominal one, fed with the simulated state.
"""

import dataclasses
import typing

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from drake_mm.systems import references
from drake_mm.systems.controllers import ReducedInverseDynamicsController, ResolvedAccelerationController
from drake_mm.model.plant_model import PlantModel
from drake_mm.model.robot import Robot
from drake_mm.model.plant_builder import add_robot
from drake_mm.model.mismatch import describe, perturbed_description
from drake_mm.systems.model_at_state import ModelAtStateEvaluator
from drake_mm.systems.projection import ConstraintProjection
from drake_mm.systems.reduced_plant import ReducedOrderPlant
from drake_mm.systems.priority_controller import priority_controller_factory
from drake_mm.viz.viewer import RobotView
from drake_mm.model.description_cache import cached_description
from drake_mm.scenario.config import Scenario
from drake_mm.scenario.reach import warn_if_goal_looks_unreachable
from drake_mm.scenario.validation import validate_scenario


@dataclasses.dataclass
class Station:
    """The built diagram and the handles a runner needs."""
    scenario: Scenario
    robot: Robot                 # the model API (own plant) of the simulated robot, for post-processing
    diagram: object
    plant: MultibodyPlant        # the simulated plant (in the diagram for "projection" and "contact")
    terms: PlantModel            # of `plant` ("contact": of the simulated robot's planar model)
    reference: object            # PiecewisePolynomial r_d(t)
    q0: np.ndarray
    eta0: np.ndarray
    log_ports: dict              # plant_state, reduced_state, tau, reference (run_log.StepRecorder)
    systems: dict
    view: RobotView = None       # with a Meshcat: draws the robot live and records the replay
    # With model mismatch: the controller's model (else the same objects as robot, plant, terms).
    controller_robot: Robot = None
    controller_plant: MultibodyPlant = None
    controller_terms: PlantModel = None
    mismatch: dict = dataclasses.field(default_factory=lambda: describe(None))   # for the summary


def make_reference(scenario: Scenario, r0: np.ndarray):
    """r_d(t) of the scenario's reference (a PiecewisePolynomial), from `reference.start`, or from
    r0 = f(q0), the pose the run starts in, when no start is given."""
    ref = scenario.reference
    start = r0 if ref.start is None else np.asarray(ref.start, float)
    if ref.kind == "line":
        return references.line(start, ref.goal, ref.duration, ref.start_time)
    if ref.kind == "quintic":
        return references.quintic(start, ref.goal, ref.duration, ref.start_time)
    return references.waypoints([start] + list(ref.points), ref.durations, ref.interpolation, ref.start_time)


def build_station(scenario: Scenario, meshcat=None, controller_factory=None, reference_factory=None) -> Station:
    """Builds the closed-loop diagram for `scenario`; `meshcat` gives it a `view` (viewer.RobotView).

    Args:
        controller_factory: optional `f(plant, terms, scenario, q0, velocity_limits)` returning the
            outer-loop LeafSystem used instead of the ResolvedAccelerationController; it needs the
            same ports (`reduced_state`, `model_at_state`, `task_reference`, `desired_acceleration`),
            e.g. task_priority.PriorityResolvedAccelerationController.
        reference_factory: optional `f(robot, q0, trajectory)` returning the system whose
            `task_reference` output (r_d, ṙ_d, r̈_d) drives the controller instead of the
            TaskReferenceSource of the scenario's reference (e.g. teleop.TeleopReference).
    """
    # The one check of a scenario built or edited in code (~0.2 ms; a loaded one passed it too), then
    # the reach warning, which needs this Robot's kinematics. The description is the shared one.
    validate_scenario(scenario)
    description = cached_description(scenario.robot)
    robot = Robot(description)
    warn_if_goal_looks_unreachable(scenario, robot)
    n, m = robot.num_positions, robot.num_actuators
    mismatch = scenario.model_mismatch.active
    true_description = perturbed_description(description, scenario.model_mismatch) if mismatch else description
    controller_robot = robot
    q0 = np.zeros(n) if scenario.initial_positions is None else np.asarray(scenario.initial_positions, float)
    eta0 = np.zeros(m) if scenario.initial_velocities is None else np.asarray(scenario.initial_velocities, float)
    trajectory = make_reference(scenario, robot.task_pose(q0))

    builder = DiagramBuilder()
    systems = {}
    add_physics = _add_contact_plant if scenario.formulation == "contact" else _add_continuous_plant
    physics = add_physics(builder, scenario, description, true_description, systems, meshcat)
    plant, terms, evaluator = physics.plant, physics.terms, physics.evaluator
    controller_plant, controller_terms = physics.controller_plant, physics.controller_terms
    # One evaluation of the model per state, shared by every consumer through Drake's cache.
    state_port = evaluator.GetOutputPort("reduced_state")
    model_at_state = evaluator.GetOutputPort("model_at_state")
    systems.update(evaluator=evaluator)

    source = builder.AddSystem(references.TaskReferenceSource(trajectory) if reference_factory is None
                               else reference_factory(controller_robot, q0, trajectory))
    limits = description.actuators
    if controller_factory is None and scenario.controller.priority:
        controller_factory = priority_controller_factory(scenario.controller.priority)
    if controller_factory is None:
        rac = builder.AddSystem(ResolvedAccelerationController(controller_plant, controller_terms,
                                                               scenario.controller, q0,
                                                               velocity_limits=limits.velocity_limits))
    else:
        rac = builder.AddSystem(controller_factory(controller_plant, controller_terms, scenario, q0,
                                                   limits.velocity_limits))
    idc = builder.AddSystem(ReducedInverseDynamicsController(controller_plant, controller_terms,
                                                             torque_limits=limits.torque_limits))
    builder.Connect(source.GetOutputPort("task_reference"), rac.GetInputPort("task_reference"))
    for controller in (rac, idc):
        builder.Connect(state_port, controller.GetInputPort("reduced_state"))
        builder.Connect(model_at_state, controller.GetInputPort("model_at_state"))
    builder.Connect(rac.GetOutputPort("desired_acceleration"), idc.GetInputPort("desired_acceleration"))
    builder.Connect(idc.GetOutputPort("actuation"), physics.actuation)
    systems.update(reference=source, rac=rac, idc=idc)

    # Logged by the runner's monitor once per step (run_log.StepRecorder), not by periodic loggers:
    # a periodic event would end integrator steps and change the numbers.
    log_ports = {"plant_state": physics.plant_state, "reduced_state": state_port,
                 "tau": idc.GetOutputPort("actuation"), "reference": source.GetOutputPort("task_reference")}
    if "converter" in systems:   # formulation contact: each wheel's slip (run_log.SLIP_FIELDS)
        log_ports.update({f"wheel_{k}": systems["converter"].GetOutputPort(k)
                          for k in ("lateral_slip", "longitudinal_slip")})
    diagram = builder.Build()
    diagram.set_name(f"drake_mm_{description.name}_{scenario.formulation}")
    if mismatch:   # post-processing (task error, residual) measures the true robot
        robot = Robot(true_description)
    # Drawn by a visualization-only diagram of its own (viz/viewer.py): outside this one, it adds no events.
    view = None if meshcat is None else RobotView(true_description, meshcat, scenario.duration,
                                                  reference=trajectory if reference_factory is None else None)
    return Station(scenario=scenario, robot=robot, diagram=diagram, plant=plant, terms=terms,
                   reference=trajectory, q0=q0, eta0=eta0, log_ports=log_ports, systems=systems,
                   view=view, controller_robot=controller_robot, controller_plant=controller_plant,
                   controller_terms=controller_terms, mismatch=describe(scenario.model_mismatch))


class _Physics(typing.NamedTuple):
    """What a formulation adds to the diagram, as the controllers and the logs see it."""
    plant: MultibodyPlant          # the simulated plant
    terms: PlantModel              # its model (formulation contact: of its planar model)
    controller_plant: MultibodyPlant
    controller_terms: PlantModel
    evaluator: ModelAtStateEvaluator      # the controller's model values, once per state
    plant_state: object            # output port: the simulated state (logged as plant_state)
    actuation: object              # input port: the controllers' τ


def _add_continuous_plant(builder, scenario, description, true_description, systems, meshcat=None) -> _Physics:
    """formulations projection and reduced: a continuous plant of the simulated robot and the
    physics system around it (ConstraintProjection, or ReducedOrderPlant eq. 8); the two differ
    only in where the plant sits (in the diagram, or a model that drives the geometry) and in
    which state feeds the evaluator. With mismatch the controllers get a standalone nominal plant
    and the physics system computes the true model from its own state port."""
    mismatch = true_description is not description
    projection = scenario.formulation == "projection"
    if projection:
        plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    else:
        scene_graph = builder.AddSystem(SceneGraph())
        plant = MultibodyPlant(time_step=0.0)   # not in the diagram: a model and a geometry source
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    terms = _finalized_terms(plant, true_description)
    controller_plant, controller_terms = _controller_model(description) if mismatch else (plant, terms)
    evaluator = builder.AddSystem(ModelAtStateEvaluator(controller_plant, controller_terms,
                                                        "plant" if projection else "reduced"))
    if projection:
        physics = builder.AddSystem(ConstraintProjection(plant, terms, scenario.constraint_stabilization))
        builder.Connect(plant.get_state_output_port(), physics.GetInputPort("state"))
        builder.Connect(physics.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port())
        state = plant_state = plant.get_state_output_port()
    else:
        physics = builder.AddSystem(ReducedOrderPlant(plant, terms))
        to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
        builder.Connect(physics.GetOutputPort("positions"), to_pose.get_input_port())
        builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
        state, plant_state = physics.GetOutputPort("state"), physics.GetOutputPort("plant_state")
    builder.Connect(state, evaluator.GetInputPort("state"))
    if not mismatch:
        builder.Connect(evaluator.GetOutputPort("model_at_state"), physics.GetInputPort("model_at_state"))
    systems[scenario.formulation] = physics
    return _Physics(plant, terms, controller_plant, controller_terms, evaluator, plant_state,
                    physics.GetInputPort("actuation"))


def _add_contact_plant(builder, scenario, description, true_description, systems, meshcat=None) -> _Physics:
    """formulation contact (systems/contact_plant.py): the discrete contact plant of the simulated robot, its
    state converted to the planar model's for the controllers (which always use a standalone
    planar plant of the nominal robot), their τ mapped to wheel and arm torques.

    `terms` is the simulated robot's planar model; `plant_state` the planar state.
    """
    from drake_mm.systems.contact_plant import ContactStateConverter, WheelTorqueMapper, build_contact_plant

    plant, _, handles = build_contact_plant(builder, true_description, scenario.contact)
    controller_plant, controller_terms = _controller_model(description)
    terms = _controller_model(true_description)[1] if true_description is not description else controller_terms
    converter = builder.AddSystem(ContactStateConverter(handles))
    mapper = builder.AddSystem(WheelTorqueMapper(handles, scenario.contact))
    evaluator = builder.AddSystem(ModelAtStateEvaluator(controller_plant, controller_terms, "plant"))
    for system in (converter, mapper):
        builder.Connect(plant.get_state_output_port(), system.GetInputPort("contact_state"))
    builder.Connect(converter.GetOutputPort("state"), evaluator.GetInputPort("state"))
    builder.Connect(mapper.GetOutputPort("actuation"), plant.get_actuation_input_port())
    systems.update(converter=converter, wheel_torques=mapper, contact=handles)
    if meshcat is not None:   # contact forces, drawn only when the monitor forces it (live): no events
        from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
        params = ContactVisualizerParams()
        params.publish_period = 1e12   # s: never within a run (Drake needs a finite period)
        systems["contact_visualizer"] = ContactVisualizer.AddToBuilder(builder, plant, meshcat, params)
    return _Physics(plant, terms, controller_plant, controller_terms, evaluator, converter.GetOutputPort("state"),
                    mapper.GetInputPort("generalized_force"))


def _controller_model(description):
    """A standalone plant (not in the diagram) and its terms: the controller's nominal model."""
    plant = MultibodyPlant(time_step=0.0)
    return plant, _finalized_terms(plant, description)


def _finalized_terms(plant, description) -> PlantModel:
    """Adds the robot to `plant`, finalizes it and returns its model terms."""
    handles = add_robot(plant, description)
    plant.Finalize()
    return PlantModel(plant, handles, description)


def set_initial_state(station: Station, context) -> None:
    """Writes q0 and η0 (as q̇0 = S(q0) η0 for the MultibodyPlant) into a diagram context."""
    q0, eta0 = station.q0, station.eta0
    if station.scenario.formulation == "contact":
        from drake_mm.systems.contact_plant import initial_contact_state
        q, v = initial_contact_state(station.systems["contact"], q0, eta0)
        plant_context = station.plant.GetMyMutableContextFromRoot(context)
        station.plant.SetPositions(plant_context, q)
        station.plant.SetVelocities(plant_context, v)
    elif station.scenario.formulation == "projection":
        plant_context = station.plant.GetMyMutableContextFromRoot(context)
        station.plant.SetPositions(plant_context, q0)
        station.plant.SetVelocities(plant_context, station.terms.constraint.configuration_kinematics(q0) @ eta0)
    else:
        reduced = station.systems["reduced"]
        reduced.set_initial_state(reduced.GetMyMutableContextFromRoot(context), q0, eta0)
