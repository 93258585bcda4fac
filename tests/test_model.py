"""The model API of the paper robot against hand derivations and finite differences."""

import numpy as np
import pytest
from conftest import along, random_state, random_states
from paper_by_hand import hand_S, hand_end_effector, hand_mass_matrix

from drake_mm.model.plant_builder import literal_chain_pose


def test_sizes_and_names(paper_robot):
    assert paper_robot.position_names == ["d1", "d2", "theta3", "theta4", "theta5"]
    assert paper_robot.num_positions == 5
    assert paper_robot.num_actuators == 4
    assert paper_robot.velocity_names[0] == "v"
    assert paper_robot.task_names == ["x_e", "y_e", "psi_e"]


def test_end_effector_matches_hand_derivation(paper_robot, rng):
    for q, _ in random_states(rng, paper_robot, 20):
        X_WE = paper_robot.end_effector_pose(q)
        np.testing.assert_allclose(X_WE.translation(), hand_end_effector(q), atol=1e-14)
        r = paper_robot.task_pose(q)
        np.testing.assert_allclose(r[:2], hand_end_effector(q)[:2], atol=1e-14)
        assert r[2] == pytest.approx(q[2] + q[3] + q[4], abs=1e-15)   # ψ_e = φ + θ4 + θ5
        # The yaw of the frame agrees with ψ_e modulo 2π.
        R = X_WE.rotation().matrix()
        assert np.cos(np.arctan2(R[1, 0], R[0, 0]) - r[2]) == pytest.approx(1.0, abs=1e-14)


def test_dh_matrix_product_matches_plant(paper_robot, rng):
    q, _ = random_state(rng, paper_robot)
    X_W5 = literal_chain_pose(paper_robot.description, q)[-1]
    assert X_W5.IsNearlyEqualTo(paper_robot.end_effector_pose(q), 1e-14)


def test_mass_matrix_matches_hand_derivation(paper_robot, rng):
    for q, _ in random_states(rng, paper_robot, 20):
        np.testing.assert_allclose(paper_robot.mass_matrix(q), hand_mass_matrix(q), atol=1e-14)


def test_gravity_does_no_work_on_a_flat_floor(paper_robot, rng):
    q, _ = random_state(rng, paper_robot)
    np.testing.assert_allclose(paper_robot.gravity(q), 0.0, atol=1e-12)


def test_paper_constraint_and_kinematic_model(paper_robot, rng):
    for q, _ in random_states(rng, paper_robot, 20):
        A, S = paper_robot.constraint_matrix(q), paper_robot.configuration_kinematics(q)
        np.testing.assert_array_equal(A[:, 0], [np.sin(q[2]), -np.cos(q[2]), 0, 0, 0])   # eq. 12
        np.testing.assert_array_equal(S, hand_S(q))                                      # eq. 13
        np.testing.assert_allclose(A.T @ S, 0.0, atol=1e-16)                              # eq. 3


def _fd(fun, x):
    return np.stack([along(fun, x, e) for e in np.eye(len(x))], axis=-1)


def test_task_jacobian_against_finite_differences(paper_robot, rng):
    for q, _ in random_states(rng, paper_robot, 10):
        np.testing.assert_allclose(paper_robot.task_jacobian(q), _fd(paper_robot.task_pose, q), atol=1e-9)


def test_posture_kinematics_bias_against_finite_differences(paper_robot, rng):
    """Ḃη = d/dt (B(q(t)) η) at constant η along q̇ = S η."""
    for q, eta in random_states(rng, paper_robot, 10):
        qdot = paper_robot.configuration_kinematics(q) @ eta
        dB = along(paper_robot.posture_kinematics, q, qdot)
        np.testing.assert_allclose(paper_robot.posture_kinematics_bias(q, eta), dB @ eta, atol=1e-8)


def test_reduced_model_definitions(paper_robot, rng):
    """M = SᵀDS and m = Sᵀ(D Ṡη + C q̇ + g), with Ṡη by finite differences of S."""
    for q, eta in random_states(rng, paper_robot, 10):
        S = paper_robot.configuration_kinematics(q)
        D = paper_robot.mass_matrix(q)
        qdot = S @ eta
        Sdot_eta = along(paper_robot.configuration_kinematics, q, qdot) @ eta
        m = S.T @ (D @ Sdot_eta + paper_robot.coriolis(q, qdot) + paper_robot.gravity(q))
        np.testing.assert_allclose(paper_robot.reduced_mass_matrix(q), S.T @ D @ S, atol=1e-15)
        np.testing.assert_allclose(paper_robot.reduced_bias(q, eta), m, atol=1e-8)


def test_coriolis_against_finite_differences_of_mass_matrix(paper_robot, rng):
    """C(q, q̇)q̇ = Ḋq̇ − ½ ∂(q̇ᵀDq̇)/∂q, with Ḋ and the gradient by finite differences."""
    q, _ = random_state(rng, paper_robot)
    qdot = rng.uniform(-1, 1, 5)
    Ddot = along(paper_robot.mass_matrix, q, qdot)
    grad = _fd(lambda x: np.array([qdot @ paper_robot.mass_matrix(x) @ qdot]), q)[0]
    np.testing.assert_allclose(paper_robot.coriolis(q, qdot), Ddot @ qdot - 0.5 * grad, atol=1e-8)


def test_literal_dh_plant_agrees_with_planar_joint_plant(paper_robot, paper_robot_dh, rng):
    for q, eta in random_states(rng, paper_robot, 20):
        qdot = rng.uniform(-2, 2, 5)
        a, b = paper_robot, paper_robot_dh
        assert a.end_effector_pose(q).IsNearlyEqualTo(b.end_effector_pose(q), 1e-12)
        for name in ("task_jacobian", "mass_matrix", "gravity", "posture_kinematics", "reduced_mass_matrix"):
            np.testing.assert_allclose(getattr(a, name)(q), getattr(b, name)(q), atol=1e-12, err_msg=name)
        np.testing.assert_allclose(a.coriolis(q, qdot), b.coriolis(q, qdot), atol=1e-12)
        np.testing.assert_allclose(a.reduced_bias(q, eta), b.reduced_bias(q, eta), atol=1e-12)
        np.testing.assert_allclose(a.posture_kinematics_bias(q, eta), b.posture_kinematics_bias(q, eta), atol=1e-12)
        # Beyond the pose: the full spatial Jacobian of the end-effector frame.
        Ja = _spatial_jacobian(a, q)
        Jb = _spatial_jacobian(b, q)
        np.testing.assert_allclose(Ja, Jb, atol=1e-12)


def _spatial_jacobian(robot, q):
    from pydrake.multibody.tree import JacobianWrtVariable
    robot.plant.SetPositions(robot._context, q)
    return robot.plant.CalcJacobianSpatialVelocity(
        robot._context, JacobianWrtVariable.kV, robot.handles.end_effector_frame, [0, 0, 0],
        robot.plant.world_frame(), robot.plant.world_frame())


def test_bad_sizes_and_values_are_named(paper_robot):
    with pytest.raises(ValueError, match=r"q: expected 5 values"):
        paper_robot.task_pose([0, 0, 0])
    with pytest.raises(ValueError, match=r"q: expected finite"):
        paper_robot.mass_matrix([0, 0, np.nan, 0, 0])
    with pytest.raises(ValueError, match=r"eta: expected 4 values"):
        paper_robot.reduced_bias(np.zeros(5), np.zeros(5))


def test_scalar_type_of_a_plant_is_drakes_template_argument(paper_robot):
    """By isinstance against MultibodyPlant_[T] (not the class name): float, AutoDiffXd, Expression."""
    from pydrake.autodiffutils import AutoDiffXd
    from pydrake.symbolic import Expression
    from drake_mm.model.plant_model import scalar_type_of
    plant = paper_robot.plant
    assert scalar_type_of(plant) is float
    assert scalar_type_of(plant.ToAutoDiffXd()) is AutoDiffXd
    assert scalar_type_of(plant.ToSymbolic()) is Expression
    with pytest.raises(TypeError, match="MultibodyPlant_"):
        scalar_type_of(paper_robot.plant.CreateDefaultContext())
