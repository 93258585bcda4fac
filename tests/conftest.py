import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

import drake_mm
from drake_mm.model import PlantModel
from drake_mm.plant_builder import add_robot
from drake_mm.projection import ConstraintProjection
from drake_mm.reduced_plant import ReducedOrderPlant


@pytest.fixture(scope="session")
def paper_robot():
    return drake_mm.load_robot("paper_5dof")


@pytest.fixture(scope="session")
def paper_robot_dh():
    return drake_mm.load_robot("paper_5dof", plant_kind="dh")


@pytest.fixture(scope="session")
def plant_and_terms(paper_robot):
    """A standalone MultibodyPlant of the paper robot and its PlantModel, for LeafSystem tests."""
    plant = MultibodyPlant(time_step=0.0)
    handles = add_robot(plant, paper_robot.description)
    plant.Finalize()
    return plant, PlantModel(plant, handles, paper_robot.description)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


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


def coast(description, q0, eta0, formulation, duration=2.0, constraint=None):
    """τ = 0 from a moving start in a small diagram at accuracy 1e-10; returns (t, q, q̇) logged every step."""
    builder = DiagramBuilder()
    if formulation == "projection":
        plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    else:
        plant = MultibodyPlant(0.0)
    handles = add_robot(plant, description)
    plant.Finalize()
    terms = PlantModel(plant, handles, description, constraint)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(terms.constraint.num_actuators)))
    if formulation == "projection":
        proj = builder.AddSystem(ConstraintProjection(plant, terms, stabilization=20.0))
        builder.Connect(plant.get_state_output_port(), proj.GetInputPort("state"))
        builder.Connect(zero.get_output_port(), proj.GetInputPort("actuation"))
        builder.Connect(proj.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port())
        logger = LogVectorOutput(plant.get_state_output_port(), builder, 0.0)
    else:
        reduced = builder.AddSystem(ReducedOrderPlant(plant, terms))
        builder.Connect(zero.get_output_port(), reduced.GetInputPort("actuation"))
        logger = LogVectorOutput(reduced.GetOutputPort("plant_state"), builder, 0.0)
    sim = Simulator(builder.Build())
    ctx = sim.get_mutable_context()
    if formulation == "projection":
        pc = plant.GetMyMutableContextFromRoot(ctx)
        plant.SetPositions(pc, q0)
        plant.SetVelocities(pc, terms.constraint.configuration_kinematics(q0) @ eta0)
    else:
        reduced.set_initial_state(reduced.GetMyMutableContextFromRoot(ctx), q0, eta0)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(duration)
    log = logger.FindLog(ctx)
    x = log.data().T
    n = description.num_positions
    return log.sample_times(), x[:, :n], x[:, n:]
