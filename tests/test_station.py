"""The station as Drake's kind: a Diagram named `station` with named systems and ports, usable in a
user's own DiagramBuilder; and the closed loop around it reproducing the pre-station numbers."""

import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, PortDataType

import drake_mm
from drake_mm.scenario.loading import load_scenario
from drake_mm.station.closed_loop import build_closed_loop, make_controller, make_reference
from drake_mm.station.formulations import Contact, Projection, Reduced, formulation_of
from drake_mm.station.station import make_station
from drake_mm.systems.references import TaskReferenceSource

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()
FORMULATIONS = {"projection": Projection, "reduced": Reduced, "contact": Contact}


def _ports(system, kind):
    count = system.num_input_ports() if kind == "input" else system.num_output_ports()
    get = system.get_input_port if kind == "input" else system.get_output_port
    return {get(i).get_name(): (get(i).size() if get(i).get_data_type() == PortDataType.kVectorValued else "abstract")
            for i in range(count)}


def _all_systems(diagram):
    for system in diagram.GetSystems():
        yield system
        if isinstance(system, Diagram):
            yield from _all_systems(system)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_station_exports_the_named_ports_of_the_paper_robot(formulation):
    """n = 5 positions, m = 4 actuators, p = 3 task rows."""
    station = make_station(load_scenario("paper_5dof", f"{{formulation: {formulation}}}"))
    assert station.get_name() == "station"
    assert isinstance(station.formulation, FORMULATIONS[formulation])
    assert _ports(station, "input") == {"actuation": 4}
    expected = {"reduced_state": 9, "task_pose": 3, "model_at_state": "abstract", "plant_state": 10,
                "query_object": "abstract"}
    if formulation == "contact":
        expected.update(wheel_lateral_slip=2, wheel_longitudinal_slip=2)
    assert _ports(station, "output") == expected


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_every_system_of_the_closed_loop_is_named(formulation):
    """Drake names an unnamed system by its address (`...@0000...`): none may be left so."""
    loop = build_closed_loop(load_scenario("paper_5dof", f"{{formulation: {formulation}}}"))
    names = [s.get_name() for s in _all_systems(loop.diagram)]
    assert all(name and "@" not in name for name in names), names
    assert {"station", "reference", "controller", "model_evaluator", "resolved_acceleration",
            "inverse_dynamics"} <= set(names)


def test_formulation_variants_come_from_the_scenario_once():
    scenario = load_scenario("paper_5dof", "{formulation: contact, contact: {time_step: 0.002}, "
                                           "constraint_stabilization: 5.0}")
    contact = formulation_of(scenario)
    assert contact == Contact(scenario.contact) and contact.config.time_step == 0.002 and contact.discrete
    projection = formulation_of(load_scenario("paper_5dof", "{constraint_stabilization: 5.0, "
                                                            "velocity_projection: false}"))
    assert projection == Projection(stabilization=5.0, velocity_projection=False) and not projection.discrete
    assert not Reduced.discrete


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_task_pose_and_reduced_state_are_the_model_at_the_initial_state(formulation, paper_robot):
    q0, eta0 = [0.1, -0.2, 0.3, 0.5, -0.4], [0.2, 0.1, -0.3, 0.25]
    station = make_station(load_scenario("paper_5dof", f"{{formulation: {formulation}, initial_positions: {q0}, "
                                                       f"initial_velocities: {eta0}}}"))
    context = station.CreateDefaultContext()
    station.set_initial_state(context)
    np.testing.assert_allclose(station.GetOutputPort("task_pose").Eval(context), paper_robot.task_pose(np.array(q0)),
                               atol=1e-14)
    np.testing.assert_allclose(station.GetOutputPort("reduced_state").Eval(context), q0 + eta0, atol=1e-14)
    values = station.GetOutputPort("model_at_state").Eval(context).values
    np.testing.assert_allclose(values.B, paper_robot.posture_kinematics(np.array(q0)), atol=1e-14)


def test_two_stations_in_one_builder_simulate_the_same_robot():
    """A projection and a reduced station side by side, each under its own paper controller and
    reference: the same physics, so the same (q, η) to the integrator's accuracy."""
    builder = DiagramBuilder()
    stations = []
    for formulation in ("projection", "reduced"):
        scenario = load_scenario("paper_5dof", f"{{formulation: {formulation}}}")
        station = builder.AddSystem(make_station(scenario, name=f"station_{formulation}"))
        controller = builder.AddSystem(make_controller(station))
        controller.set_name(f"controller_{formulation}")
        reference = builder.AddSystem(TaskReferenceSource(
            make_reference(scenario, station.controller_robot.task_pose(station.q0))))
        reference.set_name(f"reference_{formulation}")
        builder.Connect(reference.GetOutputPort("task_reference"), controller.GetInputPort("task_reference"))
        for name in ("reduced_state", "model_at_state"):
            builder.Connect(station.GetOutputPort(name), controller.GetInputPort(name))
        builder.Connect(controller.GetOutputPort("actuation"), station.GetInputPort("actuation"))
        stations.append(station)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    context = simulator.get_mutable_context()
    for station in stations:
        station.set_initial_state(context)
    simulator.AdvanceTo(1.0)
    x = [s.GetOutputPort("reduced_state").Eval(s.GetMyContextFromRoot(context)) for s in stations]
    r0 = stations[0].robot.task_pose(stations[0].q0)
    assert np.linalg.norm(x[0][:2]) > 0.01   # it moved: the line's reference left r0
    assert np.linalg.norm(stations[0].robot.task_pose(x[0][:5]) - r0) > 0.01
    np.testing.assert_allclose(x[0], x[1], atol=1e-5)


def test_a_controller_of_the_users_replaces_the_papers():
    """build_closed_loop(controller=...) takes any system with an `actuation` output: here a zero
    torque (Drake's ConstantVectorSource, its port exported under that name), so the robot coasts
    at its initial η (no friction, no turning: Ṡ = 0 and no Coriolis force)."""
    from pydrake.systems.primitives import ConstantVectorSource
    scenario = load_scenario("paper_5dof", "{formulation: reduced, initial_velocities: [0.2, 0, 0, 0]}")
    builder = DiagramBuilder()
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(4)))
    zero.set_name("zero")
    builder.ExportOutput(zero.get_output_port(), "actuation")
    controller = builder.Build()
    controller.set_name("zero_torque")
    loop = build_closed_loop(scenario, controller=controller)
    assert loop.controller is controller and loop.diagram.GetSubsystemByName("zero_torque") is controller
    simulator = Simulator(loop.diagram)
    loop.set_initial_state(simulator.get_mutable_context())
    simulator.AdvanceTo(0.5)
    x = loop.station.GetOutputPort("reduced_state").Eval(loop.station.GetMyContextFromRoot(simulator.get_context()))
    np.testing.assert_allclose(x[5:], [0.2, 0, 0, 0], atol=1e-6)   # forward motion of a free base is kept
    assert x[0] == pytest.approx(0.1, abs=1e-6)                   # d1 = v t along the heading 0


def test_a_controller_without_an_actuation_output_is_refused_naming_the_fix():
    from pydrake.systems.primitives import ConstantVectorSource
    scenario = load_scenario("paper_5dof", "{formulation: reduced}")
    zero = ConstantVectorSource(np.zeros(4))
    zero.set_name("zero")
    with pytest.raises(ValueError, match=r"^controller: system 'zero' has no output port 'actuation'; export .*"
                                         r"ExportOutput\(port, 'actuation'\)"):
        build_closed_loop(scenario, controller=zero)
    with pytest.raises(ValueError, match=r"^reference: system 'zero' has no output port 'task_reference'"):
        build_closed_loop(scenario, reference=zero)


def test_a_station_made_from_another_scenario_is_refused():
    station = make_station(load_scenario("paper_5dof", "{formulation: reduced}"))
    with pytest.raises(ValueError, match="station: was made from another scenario"):
        build_closed_loop(load_scenario("paper_5dof"), station=station)


def _station_section_code() -> str:
    section = README[README.index("## Build on the station"):]
    section = section[:section.index("\n## ", 1)]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1
    return blocks[0]


def test_the_readme_pd_controller_holds_the_arm_on_its_target_and_the_base_on_its_constraint():
    """README "Build on the station": a joint-space PD of the user's in the user's DiagramBuilder."""
    namespace = {}
    exec(compile(_station_section_code(), "README.md", "exec"), namespace)
    q, eta, q_target, residual = namespace["q"], namespace["eta"], namespace["q_target"], namespace["residual"]
    assert namespace["log"].sample_times()[-1] == pytest.approx(0.5)
    assert np.max(np.abs(q[3:, 0] - q_target)) > 0.3               # it started away from the target
    assert np.max(np.abs(q[3:, -1] - q_target)) < 1e-3             # and the PD holds it there
    assert np.max(np.abs(eta[:, -1])) < 5e-3                        # at rest
    assert np.max(np.abs(q[:3, -1] - q[:3, 0])) < 1e-3              # the damped base stayed put
    assert np.max(np.abs(residual)) < 1e-6                          # the wheels did not slide sideways


# summary.json of `drake-mm simulate paper_5dof` (formulation projection) and with
# `{formulation: reduced}`, by the code before the station (one closed diagram with factories).
# Projection: the drift correction moved from the monitor into ConstraintProjection since (the same
# steps and evaluations; before: final error 2.167834203506581e-09, residual 6.1692035716043314e-09,
# peak 0.019952640743530058, and a `velocity_projections` count, gone with the monitor's projection).
BEFORE_THE_STATION = {
    "projection": {"steps": 527, "derivative_evaluations": 1596, "log_samples": 528,
                   "final_task_error_norm": 2.1680765750091598e-09, "peak_task_error_norm": 0.019952640580137068,
                   "max_constraint_residual": 6.166855616440703e-09},
    "reduced": {"steps": 475, "derivative_evaluations": 1437, "log_samples": 476,
                "final_task_error_norm": 2.1680781343114965e-09, "peak_task_error_norm": 0.019952637990477962,
                "max_constraint_residual": 1.3877787807814457e-17},
}


@pytest.mark.parametrize("formulation", BEFORE_THE_STATION)
def test_the_default_closed_loop_reproduces_the_run_before_the_station(formulation, paper_run):
    # At the integrator those runs used (runge_kutta3 @ 1e-6; the reduced formulation's default is
    # bogacki_shampine3 @ 1e-5 since, scenario/config.FORMULATION_INTEGRATORS).
    scenario = load_scenario("paper_5dof", f"{{formulation: {formulation}, simulator_config: "
                                           "{integration_scheme: runge_kutta3, accuracy: 1e-6}}")
    if repr(scenario.simulator_config) == repr(load_scenario("paper_5dof").simulator_config) and \
            formulation == "projection":
        summary = paper_run.summary   # the bundled scenario itself (projection's default integrator): its run
    else:
        summary = drake_mm.run_scenario(scenario).summary
    assert summary["status"] == "ok"
    assert {k: summary[k] for k in BEFORE_THE_STATION[formulation]} == BEFORE_THE_STATION[formulation]


def test_only_the_variants_module_reads_the_formulation_string():
    """Code dispatches on the Formulation type; the string is read where the variant is made
    (station/formulations.py) and where the scenario checks its own fields (scenario/validation.py)."""
    package = Path(drake_mm.__file__).resolve().parent
    readers = {str(path.relative_to(package)) for path in package.rglob("*.py")
               if re.search(r"\.formulation\s*(==|!=|\bin\b)", path.read_text())}
    assert readers <= {"station/formulations.py", "scenario/validation.py"}, readers


def test_the_task_space_qp_is_a_controller_the_closed_loop_takes_as_it_is():
    """TaskSpaceQpController has the controller ports (reduced_state, model_at_state, task_reference →
    actuation): built on the station's model first, it replaces ID + RAC and tracks the paper's line."""
    from drake_mm.sim.run import run_closed_loop
    from drake_mm.systems.qp_controller import QpLimits, TaskSpaceQpController
    scenario = load_scenario("paper_5dof", "{formulation: reduced}")
    station = make_station(scenario)
    qp = TaskSpaceQpController(station.controller_plant, station.controller_plant_model, scenario.controller, station.q0,
                               QpLimits())
    qp.set_name("task_space_qp")
    loop = build_closed_loop(scenario, controller=qp, station=station)
    assert loop.diagram.GetSubsystemByName("task_space_qp") is qp
    summary = run_closed_loop(loop).summary
    assert summary["status"] == "ok" and summary["final_task_error_norm"] < 1e-6
    assert 0.01 < summary["peak_task_error_norm"] < 0.03   # the paper's transient (0.020 under ID + RAC)


def test_a_users_controller_may_hold_non_finite_discrete_state_on_the_discrete_plant():
    """Formulation contact's plant is discrete: the run checks the plant's state for finiteness, not every
    discrete state in the diagram (a controller's own, here NaN until it has a measurement, is its business)."""
    from pydrake.systems.framework import LeafSystem
    from pydrake.systems.primitives import ConstantVectorSource
    from drake_mm.sim.run import run_closed_loop

    class NotYetMeasured(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareDiscreteState(np.array([np.nan]))

    scenario = load_scenario("paper_5dof", "{formulation: contact, duration: 0.1}")
    builder = DiagramBuilder()
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(4)))
    builder.AddSystem(NotYetMeasured())
    builder.ExportOutput(zero.get_output_port(), "actuation")
    result = run_closed_loop(build_closed_loop(scenario, controller=builder.Build()), replay=False)
    assert result.summary["status"] == "ok", result.summary["reason"]
    assert result.summary["steps"] > 0 and len(result.log["t"]) > 1
