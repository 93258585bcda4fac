"""The station: one scenario's robot and physics as a Drake Diagram named `station`, in Drake's sense
(drake `examples/hardware_sim/hardware_sim.py` MakeHardwareStation, manipulation `station.py`).

It holds no controller and no reference: those are wired to its exported ports outside it, so a
user can bring their own. Every system inside is named.

    input   actuation       τ (m): the actuator forces along η (eq. 8)
    output  reduced_state   (q, η) (n + m): the state the controllers work in
    output  task_pose       r = f(q) (p), eq. 4
    output  model_at_state  the shared ModelAtState at the current state (systems/model_at_state.py)
    output  plant_state     (q, q̇) (2n) of the simulated robot (contact: its planar model's), as logged
    output  query_object    SceneGraph's, e.g. for a MeshcatVisualizer of the user's
    output  wheel_lateral_slip, wheel_longitudinal_slip   formulation contact only (2 each, m/s)
"""

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder

from drake_mm.description.types import RobotDescription
from drake_mm.model.description_cache import cached_description
from drake_mm.model.mismatch import describe, perturbed_description
from drake_mm.model.robot import Robot
from drake_mm.scenario.config import Scenario
from drake_mm.scenario.reach import warn_if_goal_looks_unreachable
from drake_mm.scenario.validation import validate_scenario
from drake_mm.station.formulations import Contact, Formulation, Physics, formulation_of


class StationDiagram(Diagram):
    """The diagram `make_station` returns, with the handles a runner or a controller needs.

    Attributes:
        scenario: the scenario it was built from (never modified).
        formulation: the scenario's formulation as its variant (station/formulations.py).
        robot: the model API of the simulated robot (the perturbed one with model mismatch), for
            post-processing a log: task error, constraint residual.
        controller_robot: the nominal robot's model API, the one controllers are designed on.
        plant, plant_model: the simulated MultibodyPlant and its PlantModel (reduced: the plant is a model
            driving the geometry, not in the diagram; contact: `plant_model` is its planar model's).
        controller_plant, controller_plant_model: the controllers' model (the same objects as plant, plant_model
            unless there is model mismatch or contact).
        q0, eta0: the initial positions (n) and actuator velocities (m).
        mismatch: the summary's model_mismatch fields (model/mismatch.py `describe`).
        contact_visualizer: formulation contact with a Meshcat: Drake's ContactVisualizer, published
            only when forced (the live view), else None.
    """

    def __init__(self, scenario: Scenario, meshcat=None, name: str = "station"):
        super().__init__()
        # The one check of a scenario built or edited in code (~0.2 ms; a loaded one passed it too), then
        # the reach warning, which needs this Robot's kinematics. The description is the shared one.
        validate_scenario(scenario)
        description = cached_description(scenario.robot)
        if scenario.position_limits is not None:   # this run's limits: the controllers', the plant's, the summary's
            description = description.with_position_limits(scenario.position_limits)
        self.controller_robot = Robot(description)
        warn_if_goal_looks_unreachable(scenario, self.controller_robot)
        true_description = perturbed_description(description, scenario.model_mismatch) \
            if scenario.model_mismatch.active else description
        self.scenario = scenario
        self.formulation: Formulation = formulation_of(scenario)
        self.robot = Robot(true_description) if true_description is not description else self.controller_robot
        n, m = self.controller_robot.num_positions, self.controller_robot.num_actuators
        self.q0 = np.zeros(n) if scenario.initial_positions is None else np.asarray(scenario.initial_positions, float)
        self.eta0 = np.zeros(m) if scenario.initial_velocities is None else np.asarray(scenario.initial_velocities,
                                                                                      float)
        self.mismatch = describe(scenario.model_mismatch)

        builder = DiagramBuilder()
        physics = self._physics = self.formulation.add_physics(builder, description, true_description)
        self.plant, self.plant_model = physics.plant, physics.plant_model
        self.controller_plant, self.controller_plant_model = physics.controller_plant, physics.controller_plant_model
        self.contact_visualizer = _add_contact_visualizer(builder, physics, meshcat) \
            if isinstance(self.formulation, Contact) else None
        _export(builder, physics)
        builder.BuildInto(self)
        self.set_name(name)

    @property
    def description(self) -> RobotDescription:
        """The simulated robot's description (the perturbed one with model mismatch)."""
        return self.robot.description

    def set_initial_state(self, context: Context) -> None:
        """Writes q0 and η0 (as q̇0 = S(q0) η0 where the plant wants q̇) into `context`: this
        station's own context or that of any diagram holding it."""
        self.formulation.set_initial_state(self._physics, context, self.q0, self.eta0)


def make_station(scenario: Scenario, meshcat=None, name: str = "station") -> StationDiagram:
    """The station of `scenario`: its robot and physics as a Diagram with the ports of the module doc.

    Args:
        scenario: a loaded Scenario (scenario.load_scenario); validated here, never modified.
        meshcat: formulation contact only: the contact forces are drawn in it when the live view
            forces a publish (it adds no event). The robot itself is drawn by the runner (viz/viewer.py).
        name: the diagram's name; two stations in one DiagramBuilder need two names.

    Raises:
        ScenarioError: a scenario field that cannot be built, named with the fix.
    """
    return StationDiagram(scenario, meshcat, name)


def _export(builder: DiagramBuilder, physics: Physics) -> None:
    evaluator = physics.evaluator
    builder.ExportInput(physics.actuation, "actuation")
    builder.ExportOutput(evaluator.GetOutputPort("reduced_state"), "reduced_state")
    builder.ExportOutput(evaluator.GetOutputPort("task_pose"), "task_pose")
    builder.ExportOutput(evaluator.GetOutputPort("model_at_state"), "model_at_state")
    builder.ExportOutput(physics.plant_state, "plant_state")
    builder.ExportOutput(physics.scene_graph.get_query_output_port(), "query_object")
    for name, port in physics.slip.items():
        builder.ExportOutput(port, name)


def _add_contact_visualizer(builder: DiagramBuilder, physics: Physics, meshcat):
    """Drake's ContactVisualizer whose periodic publish never falls within a run: the live view forces it."""
    if meshcat is None:
        return None
    from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
    params = ContactVisualizerParams()
    params.publish_period = 1e12   # s: never within a run (Drake needs a finite period)
    visualizer = ContactVisualizer.AddToBuilder(builder, physics.plant, meshcat, params)
    visualizer.set_name("contact_visualizer")
    return visualizer
