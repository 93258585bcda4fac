"""The closed loop of a scenario: the station, a reference source and a controller, wired by port name.

    reference ──task_reference──► controller ──actuation──► station
                                      ▲                        │
                                      └── reduced_state, ──────┘
                                          model_at_state

The default controller (`make_controller`) is the paper's: inverse dynamics (eq. 9) under the
resolved-acceleration law (eq. 10–11), or the strict task hierarchy of
systems/priority_controller.py when `scenario.controller.priority` is set, or, with
`controller.kind: qp`, the task-space QP of systems/qp_controller.py under the robot's limits; with a
`controller.rate` (the QP's default 500 Hz) it runs sampled, its actuation held by a ZeroOrderHold
between samples. Any system with the
same ports (inputs `reduced_state`, `model_at_state`, `task_reference`; output `actuation`) takes
its place, e.g. a torque-level controller of the user's; any system with a `task_reference`
output (r_d, ṙ_d, r̈_d) takes the reference's (e.g. teleop's sliders).
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort, System
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.trajectories import PiecewisePolynomial

from drake_mm.model.plant_model import PlantModel
from drake_mm.model.robot import Robot
from drake_mm.scenario.config import Scenario
from drake_mm.scenario.controller_config import SensorNoiseConfig, per_coordinate
from drake_mm.station.formulations import Formulation
from drake_mm.station.station import StationDiagram, make_station
from drake_mm.systems import references
from drake_mm.systems.controllers import ReducedInverseDynamicsController, ResolvedAccelerationController
from drake_mm.systems.priority_controller import priority_controller_factory
from drake_mm.systems.qp_controller import QpLimits, TaskSpaceQpController, wheel_maps
from drake_mm.systems.sensor_model import SampledSensor

CONTROLLER_PORTS = ("reduced_state", "model_at_state", "task_reference")   # inputs; output: actuation


@dataclasses.dataclass
class ClosedLoop:
    """One scenario's whole closed loop as a Diagram, and the handles a runner needs.

    The station's handles (robot, plant, plant_model, q0, ...) are read through it (the properties below).
    """
    scenario: Scenario
    diagram: Diagram               # station + reference + controller, nothing else
    station: StationDiagram
    controller: System             # inputs CONTROLLER_PORTS, output actuation
    reference: System              # output task_reference
    trajectory: PiecewisePolynomial | None   # r_d(t) of the scenario's reference; None for a reference of the caller's
    # Logged by the runner's monitor once per step (sim/log.py StepRecorder), not by periodic loggers:
    # a periodic event would end integrator steps and change the numbers.
    log_ports: dict[str, OutputPort]   # plant_state, reduced_state, tau, reference (+ contact: wheel slip)

    @property
    def robot(self) -> Robot:
        return self.station.robot

    @property
    def controller_robot(self) -> Robot:
        return self.station.controller_robot

    @property
    def formulation(self) -> Formulation:
        return self.station.formulation

    @property
    def plant(self):
        return self.station.plant

    @property
    def plant_model(self) -> PlantModel:
        return self.station.plant_model

    @property
    def controller_plant(self):
        return self.station.controller_plant

    @property
    def controller_plant_model(self) -> PlantModel:
        return self.station.controller_plant_model

    @property
    def q0(self) -> np.ndarray:
        return self.station.q0

    @property
    def eta0(self) -> np.ndarray:
        return self.station.eta0

    @property
    def mismatch(self) -> dict:
        return self.station.mismatch

    @property
    def contact_visualizer(self):
        return self.station.contact_visualizer

    def set_initial_state(self, context: Context) -> None:
        """q0 and η0 into the diagram's `context` (the station's; a reference or controller with
        state of its own keeps its default)."""
        self.station.set_initial_state(context)


def make_reference(scenario: Scenario, r0: np.ndarray) -> PiecewisePolynomial:
    """r_d(t) of the scenario's reference, from `reference.start`, or from r0 = f(q0), the pose the
    run starts in, when no start is given."""
    ref = scenario.reference
    start = r0 if ref.start is None else np.asarray(ref.start, float)
    if ref.kind == "line":
        return references.line(start, ref.goal, ref.duration, ref.start_time)
    if ref.kind == "quintic":
        return references.quintic(start, ref.goal, ref.duration, ref.start_time)
    return references.waypoints([start] + list(ref.points), ref.durations, ref.interpolation, ref.start_time)


def make_controller(station: StationDiagram, outer_loop: System | None = None) -> Diagram:
    """The paper's controller on the station's (nominal) model, as one Diagram named `controller`.

    Args:
        outer_loop: the system giving `desired_acceleration` (η̇ wanted) from `reduced_state`,
            `model_at_state` and `task_reference`; default: the ResolvedAccelerationController of
            `scenario.controller`, or its strict task hierarchy when `controller.priority` is set.

    Returns:
        inputs `reduced_state`, `model_at_state`, `task_reference`; output `actuation`: the reduced
        inverse dynamics (eq. 9) of the outer loop's acceleration, clipped to the torque limits; or,
        for `controller.kind: qp`, the QP's τ (and its `qp_status`). Sampled at `controller.rate`
        through a ZeroOrderHold when the controller has one.
    """
    scenario, plant, plant_model = station.scenario, station.controller_plant, station.controller_plant_model
    limits = station.controller_robot.description.actuators
    rate = scenario.controller.sample_rate()
    sensor = _sensor(station, rate)
    if outer_loop is None and scenario.controller.kind == "qp":
        return _sampled(make_qp_controller(station, rate), rate, ("actuation", "qp_status"), sensor)
    if outer_loop is None and scenario.controller.priority:
        outer_loop = priority_controller_factory(scenario.controller.priority)(
            plant, plant_model, scenario, station.q0, limits.velocity_limits)
        outer_loop.set_name("task_priority")
    elif outer_loop is None:
        outer_loop = ResolvedAccelerationController(plant, plant_model, scenario.controller, station.q0,
                                                    velocity_limits=limits.velocity_limits)
        outer_loop.set_name("resolved_acceleration")
    builder = DiagramBuilder()
    builder.AddSystem(outer_loop)
    inverse_dynamics = builder.AddSystem(ReducedInverseDynamicsController(plant, plant_model,
                                                                          torque_limits=limits.torque_limits))
    inverse_dynamics.set_name("inverse_dynamics")
    for name in ("reduced_state", "model_at_state"):   # one exported input feeds both
        builder.ExportInput(outer_loop.GetInputPort(name), name)
        builder.ConnectInput(name, inverse_dynamics.GetInputPort(name))
    builder.ExportInput(outer_loop.GetInputPort("task_reference"), "task_reference")
    builder.Connect(outer_loop.GetOutputPort("desired_acceleration"),
                    inverse_dynamics.GetInputPort("desired_acceleration"))
    builder.ExportOutput(inverse_dynamics.GetOutputPort("actuation"), "actuation")
    diagram = builder.Build()
    diagram.set_name("controller")
    return diagram if rate is None else _sampled(diagram, rate, ("actuation",), sensor)


def make_qp_controller(station: StationDiagram, rate: float, solve_every_tick: bool = False) -> TaskSpaceQpController:
    """The task-space QP on the station's (nominal) model, bounded by its description's limits, unsampled
    (make_controller samples it).

    Args:
        rate: Hz, the period of its velocity bounds.
        solve_every_tick: solve the program even when the unconstrained optimum holds every bound.
    """
    d = station.controller_robot.description
    torque, velocity = d.actuators.torque_limits, d.actuators.velocity_limits
    lower, upper = d.position_limits()
    base = d.base
    maps = wheel_maps(station.controller_plant_model.constraint, d, len(station.eta0))
    wheels = {} if maps is None else {"wheel_speed": base.wheel_speed_limit, "wheel_torque": base.wheel_torque_limit,
                                      "wheel_speed_map": maps[0], "wheel_torque_map": maps[1]}
    limits = QpLimits(torque_lower=None if torque is None else -np.asarray(torque, float),
                      torque_upper=None if torque is None else np.asarray(torque, float),
                      velocity=None if velocity is None else np.asarray(velocity, float),
                      position_lower=lower, position_upper=upper, **wheels)
    qp = TaskSpaceQpController(station.controller_plant, station.controller_plant_model, station.scenario.controller,
                               station.q0, limits, period=1.0 / rate, solve_every_tick=solve_every_tick)
    qp.set_name("task_space_qp")
    return qp


def _sensor(station: StationDiagram, rate: float | None) -> SampledSensor | None:
    """The scenario's noise and delay on what the controller sees (None when it sees the true state now)."""
    config = station.scenario.controller
    if rate is None or not config.imperfect_sensing():
        return None
    n, m = len(station.q0), len(station.eta0)
    noise = config.noise or SensorNoiseConfig()
    sensor = SampledSensor(1.0 / rate, np.concatenate([per_coordinate(noise.q, n), per_coordinate(noise.eta, m)]),
                           noise.seed, int(config.delay_periods), np.concatenate([station.q0, station.eta0]))
    sensor.set_name("sensor")
    return sensor


def _sampled(controller: System, rate: float, outputs: tuple[str, ...], sensor: SampledSensor | None = None) -> Diagram:
    """`controller` run at `rate` Hz: each output held between samples by a ZeroOrderHold, so the
    controller is evaluated at the sample times only.

    Args:
        sensor: between the state and the controller (noise, delay); the controller then computes its
            model from what the sensor says (its `model_at_state` input, the true state's, is not exported).
    """
    builder = DiagramBuilder()
    builder.AddSystem(controller)
    for name in CONTROLLER_PORTS:
        if not controller.HasInputPort(name):
            continue
        if sensor is not None and name == "reduced_state":
            builder.AddSystem(sensor)
            builder.ExportInput(sensor.GetInputPort("reduced_state"), name)
            builder.Connect(sensor.GetOutputPort("measured_state"), controller.GetInputPort(name))
        elif sensor is None or name != "model_at_state":
            builder.ExportInput(controller.GetInputPort(name), name)
    for name in outputs:
        port = controller.GetOutputPort(name)
        hold = builder.AddSystem(ZeroOrderHold(1.0 / rate, port.size()))
        hold.set_name(f"{name}_hold")
        builder.Connect(port, hold.get_input_port())
        builder.ExportOutput(hold.get_output_port(), name)
    diagram = builder.Build()
    diagram.set_name("controller")
    return diagram


def find_qp(system: System) -> TaskSpaceQpController | None:
    """The task-space QP inside `system` (the controller, or a diagram around it), None if it has none."""
    if isinstance(system, TaskSpaceQpController):
        return system
    if isinstance(system, Diagram):
        for child in system.GetSystems():
            found = find_qp(child)
            if found is not None:
                return found
    return None


def build_closed_loop(scenario: Scenario, controller: System | None = None, reference: System | None = None,
                      meshcat=None, station: StationDiagram | None = None) -> ClosedLoop:
    """The station of `scenario` with its reference and a controller, in one Diagram.

    Args:
        controller: any system with inputs `reduced_state`, `model_at_state`, `task_reference` and
            output `actuation` (an input it lacks stays unconnected); default `make_controller(station)`.
        reference: any system with output `task_reference` (r_d, ṙ_d, r̈_d; 3p); default the
            TaskReferenceSource of the scenario's reference.
        meshcat: given to make_station (formulation contact draws its contact forces there).
        station: a station already made from `scenario` (e.g. to build a controller on its model
            first); default a new one.

    Returns:
        The ClosedLoop; `ClosedLoop.set_initial_state(context)` writes q0, η0 into a context of it.
    """
    if station is None:
        station = make_station(scenario, meshcat)
    elif station.scenario is not scenario:
        raise ValueError("station: was made from another scenario; pass the scenario it was made from "
                         "(station.scenario) or no station")
    trajectory = None
    if reference is None:
        trajectory = make_reference(scenario, station.controller_robot.task_pose(station.q0))
        reference = references.TaskReferenceSource(trajectory)
        reference.set_name("reference")
    controller = make_controller(station) if controller is None else controller
    for field, system, port in (("controller", controller, "actuation"), ("reference", reference, "task_reference")):
        if not system.HasOutputPort(port):
            raise ValueError(f"{field}: system {system.get_name()!r} has no output port {port!r}; export its output "
                             f"under that name (DiagramBuilder.ExportOutput(port, {port!r}) in a Diagram around it)")
    builder = DiagramBuilder()
    for system in (station, reference, controller):
        builder.AddSystem(system)
    if controller.HasInputPort("task_reference"):
        builder.Connect(reference.GetOutputPort("task_reference"), controller.GetInputPort("task_reference"))
    for name in ("reduced_state", "model_at_state"):
        if controller.HasInputPort(name):
            builder.Connect(station.GetOutputPort(name), controller.GetInputPort(name))
    builder.Connect(controller.GetOutputPort("actuation"), station.GetInputPort("actuation"))
    log_ports = {"plant_state": station.GetOutputPort("plant_state"),
                 "reduced_state": station.GetOutputPort("reduced_state"),
                 "tau": controller.GetOutputPort("actuation"), "reference": reference.GetOutputPort("task_reference")}
    log_ports.update({name: station.GetOutputPort(name) for name in ("wheel_lateral_slip", "wheel_longitudinal_slip")
                      if station.HasOutputPort(name)})
    diagram = builder.Build()
    diagram.set_name(f"drake_mm_{station.controller_robot.name}_{scenario.formulation}")
    return ClosedLoop(scenario=scenario, diagram=diagram, station=station, controller=controller,
                      reference=reference, trajectory=trajectory, log_ports=log_ports)
