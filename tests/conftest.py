import ast
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

import drake_mm
from drake_mm.model.plant_model import PlantModel
from drake_mm.model.robot import rotation_log
from drake_mm.model.plant_builder import add_robot
from drake_mm.systems.projection import ConstraintProjection
from drake_mm.systems.reduced_plant import ReducedOrderPlant
from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario


@pytest.fixture(scope="session")
def paper_robot():
    return drake_mm.load_robot("paper_5dof")


@pytest.fixture(scope="session")
def paper_robot_dh():
    return drake_mm.load_robot("paper_5dof", plant_kind="dh")


@pytest.fixture(scope="session")
def plant_and_model(paper_robot):
    """A standalone MultibodyPlant of the paper robot and its PlantModel, for LeafSystem tests."""
    plant = MultibodyPlant(time_step=0.0)
    handles = add_robot(plant, paper_robot.description)
    plant.Finalize()
    return plant, PlantModel(plant, handles, paper_robot.description)


@pytest.fixture(scope="session")
def paper_run():
    """The paper example as bundled (diagrams/paper_5dof.yaml: 10 s, projection), run once for the tests
    that check its result; they read it and never change it."""
    return run_scenario(load_scenario("paper_5dof"))


# A plain pseudo-inverse (no null-space objective, no damping) on a goal 0.5 m to the side of the paper
# example's start: θ4 runs to π/2, B turns singular and the integrator's step collapses during the line.
SINGULAR_LATERAL = ("{reference: {goal: [0.248, 0.676, 0.9]}, controller: {null_space: {objective: none}, "
                    "damped_least_squares: {threshold: 0.0}}}")


@pytest.fixture(scope="session")
def singular_lateral_run(tmp_path_factory):
    """The SINGULAR_LATERAL run, once, with its files written (its `out_dir`); read, never changed."""
    return run_scenario(load_scenario("paper_5dof", SINGULAR_LATERAL), tmp_path_factory.mktemp("singular_lateral"))


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def written(path, text):
    """`path`, after writing `text` to it (UTF-8): a test's input file in one line."""
    path.write_text(text, encoding="utf-8")
    return path


def pytest_xdist_auto_num_workers(config):
    """`-n auto` (pyproject's addopts): one test process per core, at most 4 (each holds Drake, numba's
    kernels and a plant or two: a few hundred MB), at least 1."""
    import os
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 4))


def has_example_robot_data(robot_dir: str) -> bool:
    """Is example-robot-data's `robots/<robot_dir>` installed (the stock_arms extra: TIAGo, PR2)?"""
    return any((Path(root) / "cmeel.prefix/share/example-robot-data/robots" / robot_dir).is_dir()
               for root in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})


def load_example_robot(name: str, robot_dir: str):
    """The bundled robot `name` read from example-robot-data's `robot_dir`, or the test skipped."""
    if not has_example_robot_data(robot_dir):
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return drake_mm.load_robot(name)


def random_q(rng, n, steer=None):
    """A configuration: angles in (−π, π), the base position in (−2, 2)²; a steering angle at index
    `steer` kept to |δ| < 1 rad (57°), away from tan δ's pole."""
    q = rng.uniform(-np.pi, np.pi, n)
    q[:2] = rng.uniform(-2, 2, 2)
    if steer is not None:
        q[steer] = rng.uniform(-1.0, 1.0)
    return q


def random_state(rng, robot):
    q = random_q(rng, robot.num_positions)
    eta = rng.uniform(-1, 1, robot.num_actuators)
    return q, eta


def random_states(rng, robot, count):
    """`count` draws of random_state, for the tests that check a formula at several states."""
    for _ in range(count):
        yield random_state(rng, robot)


def coast(description, q0, eta0, formulation, duration=2.0, constraint=None):
    """τ = 0 from a moving start in a small diagram at accuracy 1e-10; returns (t, q, q̇) logged every step."""
    builder = DiagramBuilder()
    if formulation == "projection":
        plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    else:
        plant = MultibodyPlant(0.0)
    handles = add_robot(plant, description)
    plant.Finalize()
    plant_model = PlantModel(plant, handles, description, constraint)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant_model.constraint.num_actuators)))
    if formulation == "projection":
        proj = builder.AddSystem(ConstraintProjection(plant, plant_model, stabilization=20.0))
        builder.Connect(plant.get_state_output_port(), proj.GetInputPort("state"))
        builder.Connect(zero.get_output_port(), proj.GetInputPort("actuation"))
        builder.Connect(proj.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port())
        logger = LogVectorOutput(plant.get_state_output_port(), builder, 0.0)
    else:
        reduced = builder.AddSystem(ReducedOrderPlant(plant, plant_model))
        builder.Connect(zero.get_output_port(), reduced.GetInputPort("actuation"))
        logger = LogVectorOutput(reduced.GetOutputPort("plant_state"), builder, 0.0)
    sim = Simulator(builder.Build())
    ctx = sim.get_mutable_context()
    if formulation == "projection":
        pc = plant.GetMyMutableContextFromRoot(ctx)
        plant.SetPositions(pc, q0)
        plant.SetVelocities(pc, plant_model.constraint.configuration_kinematics(q0) @ eta0)
    else:
        reduced.set_initial_state(reduced.GetMyMutableContextFromRoot(ctx), q0, eta0)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(duration)
    log = logger.FindLog(ctx)
    x = log.data().T
    n = description.num_positions
    return log.sample_times(), x[:, :n], x[:, n:]


def along(fun, q, dq, h=1e-6):
    """d/ds fun(q + s dq) at s = 0 by central differences: the independent reference for rate terms."""
    return (fun(q + h * dq) - fun(q - h * dq)) / (2 * h)


def pose_derivative(robot, q, dq, h=1e-6):
    """d/ds of the end-effector pose along q + s dq in a pose task's coordinates: (velocity,
    angular velocity in world), the latter as log(R(q + h dq) R(q − h dq)ᵀ) / 2h."""
    a, b = robot.end_effector_pose(q + h * dq), robot.end_effector_pose(q - h * dq)
    return np.concatenate([(a.translation() - b.translation()) / (2 * h),
                           rotation_log(a.rotation() @ b.rotation().inverse()) / (2 * h)])


def evaluate(system, context, output, **inputs):
    """Fix the named input ports of `system` in `context`, then evaluate the output port `output`."""
    for port, value in inputs.items():
        system.GetInputPort(port).FixValue(context, value)
    return system.GetOutputPort(output).Eval(context)


def reduced_derivatives(reduced, context, q, eta, tau):
    """(q̇, η̇) of a ReducedOrderPlant at (q, η) under τ; `context` keeps that state for its outputs."""
    reduced.set_initial_state(context, q, eta)
    reduced.GetInputPort("actuation").FixValue(context, tau)
    return reduced.EvalTimeDerivatives(context).CopyToVector()


def run_cli(*args, preexec_fn=None, timeout=120):
    """`drake-mm *args` in a fresh interpreter, as a user runs it; its output captured as text."""
    return subprocess.run([sys.executable, "-m", "drake_mm.cli", *args], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=preexec_fn)


def scenario_error(robot, text):
    """The ScenarioError that loading `robot`'s scenario with the override `text` raises."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(robot, text)
    return info.value


def assert_converged(robot, scenario, result):
    """A closed-loop run that ended ok, on the goal and on the constraint."""
    s = result.summary
    assert s["status"] == "ok", s["reason"]
    assert s["final_task_error_norm"] < 1e-6
    assert s["max_constraint_residual"] < 1e-8
    np.testing.assert_allclose(robot.task_error(np.asarray(scenario.reference.goal), result.log["r"][-1]), 0.0,
                               atol=1e-6)


def imported_modules(path):
    """Every module a source file imports, at the top or inside functions: `import a.b` gives a.b,
    `from a import b` gives a and a.b (b may be a module)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
            yield from (f"{node.module}.{alias.name}" for alias in node.names)
