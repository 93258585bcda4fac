"""Bundled robots beyond the paper (models/*.yaml with a scenario in diagrams/): for each,
the model against finite differences, AᵀS = 0, energy conservation with τ = 0 and the
bundled closed-loop scenario converging.

Energy: the PUMA arms move vertically, so gravity does work; the conserved quantity is
kinetic + potential energy, with the potential from the same plant
(MultibodyPlant.CalcPotentialEnergy; Drake's default gravity stays on)."""

import numpy as np
import pytest
from conftest import along, assert_converged, coast, pose_derivative, random_q

import drake_mm
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

# name -> (steering index or None, a start state q0 for the energy test, its task kind)
ROBOTS = {
    "puma560_diffdrive": (None, [0.1, -0.2, 0.4, 0.3, 0.8, -1.2, 0.5, 0.9, -0.3], "pose"),
    "puma560_omni": (None, [0.1, -0.2, 0.4, 0.3, 0.8, -1.2, 0.5, 0.9, -0.3], "pose"),
    "car_like_6dof": (3, [0.1, -0.2, 0.4, 0.3, 0.3, 0.6], "planar_posture"),
}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    return drake_mm.load_robot(request.param)


def _task_derivative(robot, q, dq):
    """d/ds of the task along q + s dq in J's coordinates (a pose: velocity and angular velocity)."""
    if robot.description.task.kind != "pose":
        return along(robot.task_pose, q, dq)
    return pose_derivative(robot, q, dq)


def test_description_and_sizes(robot):
    steer, q0, kind = ROBOTS[robot.name]
    assert robot.description.task.kind == kind
    assert robot.plant_model.task_size == (6 if kind == "pose" else 3)
    assert robot.num_positions == len(q0)


def test_model_against_finite_differences(robot, rng):
    steer = ROBOTS[robot.name][0]
    n = robot.num_positions
    for _ in range(6):
        q = random_q(rng, n, steer)
        eta = rng.uniform(-1, 1, robot.num_actuators)
        S, A = robot.configuration_kinematics(q), robot.constraint_matrix(q)
        np.testing.assert_allclose(A.T @ S, 0.0, atol=1e-15)
        qdot = S @ eta
        J = robot.task_jacobian(q)
        J_fd = np.stack([_task_derivative(robot, q, e) for e in np.eye(n)], axis=-1)
        np.testing.assert_allclose(J, J_fd, atol=1e-8)
        dB = along(robot.posture_kinematics, q, qdot)
        np.testing.assert_allclose(robot.posture_kinematics_bias(q, eta), dB @ eta, atol=1e-7)
        # m = Sᵀ(D Ṡη + C q̇ + g), and g = ∂V/∂q (the plant's potential energy)
        Sdot_eta = along(robot.configuration_kinematics, q, qdot) @ eta
        m = S.T @ (robot.mass_matrix(q) @ Sdot_eta + robot.coriolis(q, qdot) + robot.gravity(q))
        np.testing.assert_allclose(robot.reduced_bias(q, eta), m, atol=1e-7)
        np.testing.assert_allclose(robot.gravity(q), [along(lambda x: _potential(robot, x), q, e) for e in np.eye(n)],
                                   atol=1e-6)


def _potential(robot, q):
    robot._set(q)
    return robot.plant.CalcPotentialEnergy(robot._context)


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_energy_is_conserved_with_zero_torque(robot, formulation):
    steer, q0, kind = ROBOTS[robot.name]
    q0 = np.asarray(q0)
    eta0 = np.linspace(0.6, -0.5, robot.num_actuators)
    # The PUMA swings fast under gravity (many steps): a shorter coast still moves every joint.
    _, q, qdot = coast(robot.description, q0, eta0, formulation, duration=0.3 if kind == "pose" else 1.0)
    kinetic = np.array([robot.kinetic_energy(a, b) for a, b in zip(q, qdot)])
    potential = np.array([_potential(robot, a) for a in q])
    energy = kinetic + potential
    scale = max(np.ptp(kinetic), kinetic[0])
    assert scale > 0.1
    assert np.max(np.abs(energy - energy[0])) <= 1e-6 * scale
    if kind == "pose":
        assert np.ptp(potential) > 1.0   # the arm really fell: gravity did work
    if robot.num_constraints:
        residual = np.array([robot.constraint_residual(a, b) for a, b in zip(q, qdot)])
        assert np.max(np.abs(residual)) <= 1e-8


DURATIONS = {"puma560_diffdrive": 7.0, "puma560_omni": 7.0, "car_like_6dof": 10.0}


def test_bundled_scenario_converges(robot):
    scenario = load_scenario(robot.name, f"{{duration: {DURATIONS[robot.name]}}}")
    assert scenario.robot == robot.name
    result = run_scenario(scenario)
    assert_converged(robot, scenario, result)
