"""Task priority (drake_mm/systems/priority_controller.py): a lower task never disturbs a higher one."""

import numpy as np
import pytest
from conftest import random_state

from drake_mm.kernels.task import wrap_angle
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.station.closed_loop import build_closed_loop, make_controller
from drake_mm.station.station import make_station
from drake_mm.systems.priority_controller import PriorityResolvedAccelerationController, heading_task, paper_hierarchy, priority_controller_factory
from drake_mm.scenario.controller_config import PriorityTask


def _state(rng, robot):
    q, eta = random_state(rng, robot)
    q[3] = rng.uniform(-1.0, 1.0)   # away from cos θ4 = 0
    q[4] = rng.uniform(0.3, 1.2)    # arm bent: B full rank
    return q, eta


def _commanded(robot, q, eta, ref, K0, K1):
    """The task acceleration r̈ = Ba + Ḃη the law must produce: r̈_d + K1 ė + K0 e (every row of r),
    computed from the Robot API."""
    r, B = robot.task_pose(q), robot.posture_kinematics(q)
    e = ref[:3] - r
    e[2] = wrap_angle(e[2])
    return ref[6:] + K1 * (ref[3:6] - B @ eta) + K0 * e


def _output(controller, ctx, q, eta, ref, heading=None):
    controller.GetInputPort("reduced_state").FixValue(ctx, np.concatenate([q, eta]))
    controller.GetInputPort("task_reference").FixValue(ctx, ref)
    if heading is not None:
        controller.GetInputPort("heading_reference").FixValue(ctx, heading)
    return controller.GetOutputPort("desired_acceleration").Eval(ctx)


def test_a_lower_task_never_disturbs_a_higher_one(paper_robot, plant_and_model, rng):
    plant, plant_model = plant_and_model
    # Position (x_e, y_e) > orientation ψ_e > base heading: 4 rows on 4 actuators, then a
    # 2-row arm posture that cannot also be met (conflict, damped).
    tasks = paper_hierarchy() + [heading_task(0.0),
                                 PriorityTask("arm", [3, 4], source="configuration", target=[0.0, 0.0])]
    controller = PriorityResolvedAccelerationController(plant, plant_model, tasks)
    ctx = controller.CreateDefaultContext()
    K = np.full(3, 16.0), np.full(3, 8.0)
    for _ in range(5):
        q, eta = _state(rng, paper_robot)
        ref = rng.uniform(-1, 1, 9)
        B, bias = paper_robot.posture_kinematics(q), paper_robot.posture_kinematics_bias(q, eta)
        w = _commanded(paper_robot, q, eta, ref, *K)
        a = _output(controller, ctx, q, eta, ref, heading=rng.uniform(-1, 1, 3))
        assert np.allclose(B[:2] @ a + bias[:2], w[:2], atol=1e-10)
        for _ in range(3):   # task 2 (and 3) asked for something wildly different
            wild = ref.copy()
            wild[[2, 5, 8]] = rng.uniform(-50, 50, 3)
            a2 = _output(controller, ctx, q, eta, wild, heading=rng.uniform(-50, 50, 3))
            assert np.allclose(B[:2] @ a2, B[:2] @ a, atol=1e-10)
            assert np.allclose(B[:2] @ a2 + bias[:2], w[:2], atol=1e-10)
            assert not np.allclose(a2, a)   # the lower tasks did act


def test_compatible_tasks_are_all_met(paper_robot, plant_and_model, rng):
    plant, plant_model = plant_and_model
    controller = PriorityResolvedAccelerationController(plant, plant_model, paper_hierarchy() + [heading_task()])
    ctx = controller.CreateDefaultContext()
    S = paper_robot.configuration_kinematics
    for _ in range(5):
        q, eta = _state(rng, paper_robot)
        ref, heading = rng.uniform(-1, 1, 9), rng.uniform(-1, 1, 3)
        a = _output(controller, ctx, q, eta, ref, heading=heading)
        w = _commanded(paper_robot, q, eta, ref, np.full(3, 16.0), np.full(3, 8.0))
        B, bias = paper_robot.posture_kinematics(q), paper_robot.posture_kinematics_bias(q, eta)
        assert np.allclose(B @ a + bias, w, atol=1e-8)
        # heading: q̈_2 = (S a + Ṡη)_2, and S's heading row is constant here (φ̇ = η_1)
        e = wrap_angle(heading[0] - q[2])
        assert np.isclose(S(q)[2] @ a, heading[2] + 8.0 * (heading[1] - S(q)[2] @ eta) + 16.0 * e, atol=1e-8)


def test_single_task_is_the_rac(paper_robot, plant_and_model, rng):
    """One task on all of r with the same gains: the RAC law's task part (B a + Ḃη = w)."""
    plant, plant_model = plant_and_model
    controller = PriorityResolvedAccelerationController(plant, plant_model, [PriorityTask("r", [0, 1, 2])])
    ctx = controller.CreateDefaultContext()
    q, eta = _state(rng, paper_robot)
    ref = rng.uniform(-1, 1, 9)
    a = _output(controller, ctx, q, eta, ref)
    B, bias = paper_robot.posture_kinematics(q), paper_robot.posture_kinematics_bias(q, eta)
    assert np.allclose(B @ a + bias, _commanded(paper_robot, q, eta, ref, np.full(3, 16.0), np.full(3, 8.0)))


def test_bad_tasks_are_rejected(plant_and_model):
    plant, plant_model = plant_and_model
    with pytest.raises(ValueError, match="indices"):
        PriorityResolvedAccelerationController(plant, plant_model, [PriorityTask("x", [3])])
    with pytest.raises(ValueError, match="source"):
        PriorityResolvedAccelerationController(plant, plant_model, [PriorityTask("x", [0], source="joint")])
    with pytest.raises(ValueError, match=r"tasks\[1\]\.name: .*unique"):
        PriorityResolvedAccelerationController(plant, plant_model, [PriorityTask("x", [0]), PriorityTask("x", [1])])
    with pytest.raises(ValueError, match=r"tasks\[0\]\.indices: .*distinct"):
        PriorityResolvedAccelerationController(plant, plant_model, [PriorityTask("x", [1, 1])])
    with pytest.raises(ValueError, match=r"indices: .*coordinates of q in 0\.\.4"):
        PriorityResolvedAccelerationController(plant, plant_model, [PriorityTask("h", [5], source="configuration")])


def test_closed_loop_top_task_follows_its_error_dynamics_under_conflict(paper_robot):
    """Task 1 = all of r = (x_e, y_e, ψ_e), held at a goal off the start; task 2 = an arm
    posture far from the one task 1 needs (3 + 2 rows on 4 actuators: they conflict).
    With η0 = 0, e(t) = e0 (1 + 4t) e^{−4t} (K0 = 16, K1 = 8, critically damped)."""
    q0 = [0.0, 0.0, 0.0, 0.3, 0.6]
    r0 = paper_robot.task_pose(np.array(q0))
    goal = (r0 + np.array([0.15, -0.1, 0.3])).tolist()
    # The error to 1e-6 of the analytic one along the way needs runge_kutta3 @ 1e-6 (the reduced
    # formulation's default, bogacki_shampine3 @ 1e-5, is 1.4e-6 off here).
    scenario = load_scenario("paper_5dof", "{formulation: reduced, duration: 2.0, log_period: 0.05, "
                                           "simulator_config: {integration_scheme: runge_kutta3, accuracy: 1e-6}, "
                                           f"initial_positions: {q0}, reference: "
                                           f"{{start: {goal}, goal: {goal}, duration: 1.0}}}}")
    tasks = [PriorityTask("r", [0, 1, 2], K0=[16.0] * 3, K1=[8.0] * 3),
             PriorityTask("arm", [3, 4], source="configuration", target=[1.2, -0.5], K0=[16.0] * 2, K1=[8.0] * 2)]
    station = _with_priority(scenario, tasks)
    assert isinstance(station.controller.GetSubsystemByName("user_priority"), PriorityResolvedAccelerationController)
    result = _run(station)
    t, error = result["t"], result["task_error"]
    e0 = np.array(goal) - r0
    analytic = np.outer((1 + 4 * t) * np.exp(-4 * t), e0)
    assert np.max(np.abs(error - analytic)) < 1e-6
    q_final = result["q"][-1]
    assert np.linalg.norm(q_final[3:] - [1.2, -0.5]) > 0.1   # task 2 could not be met (it conflicts) ...
    assert np.linalg.norm(result["q"][0][3:] - [1.2, -0.5]) > np.linalg.norm(q_final[3:] - [1.2, -0.5])  # ... but moved towards it


def _with_priority(scenario, tasks):
    """The closed loop with the hierarchy `tasks` (priority_controller_factory) as the controller's outer loop."""
    station = make_station(scenario)
    outer_loop = priority_controller_factory(tasks)(station.controller_plant, station.controller_plant_model, scenario,
                                                     station.q0, station.description.actuators.velocity_limits)
    outer_loop.set_name("user_priority")
    return build_closed_loop(scenario, controller=make_controller(station, outer_loop), station=station)


def _run(station):
    from drake_mm.sim.simulator import prepare_simulator
    simulator, monitor = prepare_simulator(station)
    simulator.AdvanceTo(station.scenario.duration)
    return monitor.log()


def test_default_station_is_unchanged():
    """Without a controller or reference of the caller's, build_closed_loop uses the RAC and the scenario's reference."""
    from drake_mm.systems.controllers import ResolvedAccelerationController
    from drake_mm.systems.references import TaskReferenceSource
    station = build_closed_loop(load_scenario("paper_5dof", "{formulation: reduced, duration: 0.1}"))
    assert isinstance(station.controller.GetSubsystemByName("resolved_acceleration"), ResolvedAccelerationController)
    assert isinstance(station.reference, TaskReferenceSource)
    assert run_scenario(station.scenario).summary["status"] == "ok"


def test_priority_from_the_scenario_file_equals_the_python_api():
    """`controller.priority` in YAML builds the same hierarchy as priority_controller_factory."""
    tasks_yaml = ("priority: [{name: position, indices: [0, 1]}, "
                  "{name: heading, indices: [2], source: configuration, wrap: true, target: [0.5]}]")
    from_yaml = run_scenario(load_scenario("paper_5dof", f"{{duration: 2.0, controller: {{{tasks_yaml}}}}}"))
    tasks = [PriorityTask("position", [0, 1]),
             PriorityTask("heading", [2], source="configuration", wrap=True, target=[0.5])]
    station = _with_priority(load_scenario("paper_5dof", "{duration: 2.0}"), tasks)
    assert isinstance(build_closed_loop(load_scenario("paper_5dof", f"{{controller: {{{tasks_yaml}}}}}"))
                      .controller.GetSubsystemByName("task_priority"), PriorityResolvedAccelerationController)
    from_api = _run(station)
    np.testing.assert_array_equal(from_yaml.log["q"][-1], from_api["q"][-1])
    assert from_yaml.summary["status"] == "ok"


def test_a_hierarchy_of_configuration_tasks_only_runs_and_meets_its_target():
    """No task selects rows of r, so the controller reads no task_reference; the station still wires
    the RAC's ports, and the heading obeys ë + 8ė + 16e = 0: e(t) = e0 (1 + 4t) e^{−4t}."""
    text = ("{formulation: reduced, duration: 3.0, controller: {priority: "
            "[{name: heading, indices: [2], source: configuration, target: [0.5], K0: 16, K1: 8}]}}")
    result = run_scenario(load_scenario("paper_5dof", text))
    assert result.summary["status"] == "ok"
    t, heading = result.log["t"], result.log["q"][:, 2]
    expected = 0.5 - 0.5 * (1 + 4 * t) * np.exp(-4 * t)
    np.testing.assert_allclose(heading, expected, atol=1e-4)


def test_a_priority_task_takes_one_gain_for_all_its_indices():
    from drake_mm.systems.task_hierarchy import task_gains
    one = load_scenario("paper_5dof", "{controller: {priority: [{name: p, indices: [0, 1], K0: 9, K1: [6, 6]}]}}")
    K0, K1 = task_gains(one.controller.priority[0])
    assert K0.tolist() == [9.0, 9.0] and K1.tolist() == [6.0, 6.0]


@pytest.mark.parametrize("task,field,words", [
    ("{name: a, indices: [0, 5]}", "controller.priority[0].indices", "0..2"),
    ("{name: a, indices: [3], source: joints}", "controller.priority[0].source", "expected one of"),
    ("{name: a, indices: [0], K0: [1, 2]}", "controller.priority[0].K0", "expected 1 values"),
    ("{name: a, indices: [0, 1], K0: 0}", "controller.priority[0].K0", "positive"),
    ("{name: '', indices: [0]}", "controller.priority[0].name", "unique"),
])
def test_bad_priority_fields_are_named(task, field, words):
    from drake_mm.scenario.config import ScenarioError
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_5dof", f"{{controller: {{priority: [{task}]}}}}")
    assert field in str(info.value) and words in str(info.value), str(info.value)


def test_null_space_damping_acts_on_eta_in_the_null_space_of_the_hierarchy(paper_robot, plant_and_model, rng):
    """a = B_1⁺ w_1 − d (I − B_1⁺ B_1) η for one well-conditioned task (no DLS damping): the
    motion the task leaves free is damped at rate d, computed here with numpy's pinv."""
    plant, plant_model = plant_and_model
    task = [PriorityTask("position", [0, 1])]
    for damping in (0.0, 3.0, 10.0):
        controller = PriorityResolvedAccelerationController(plant, plant_model, task, null_space_damping=damping)
        ctx = controller.CreateDefaultContext()
        for _ in range(3):
            q, eta = _state(rng, paper_robot)
            ref = rng.uniform(-1, 1, 9)
            B = paper_robot.posture_kinematics(q)[:2]
            assert np.linalg.svd(B, compute_uv=False)[-1] > 0.05   # above the DLS threshold: B# = B⁺
            w = _commanded(paper_robot, q, eta, ref, np.full(3, 16.0), np.full(3, 8.0))[:2] \
                - paper_robot.posture_kinematics_bias(q, eta)[:2]
            B_pinv = np.linalg.pinv(B)
            N = np.eye(4) - B_pinv @ B
            assert np.linalg.norm(N @ eta) > 1e-2   # η has a null-space part to damp
            expected = B_pinv @ w - damping * N @ eta
            np.testing.assert_allclose(_output(controller, ctx, q, eta, ref), expected, atol=1e-9)
