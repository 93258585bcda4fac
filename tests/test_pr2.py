"""Willow Garage's PR2 from its own URDF (models/pr2.yaml, example-robot-data's pr2_description): a second
real robot, holonomic (omnidirectional: S = I), with two 7-DOF arms and a telescoping torso.

Against independent references: Pinocchio's URDF parser on the same file with a planar root joint and
the same joints held (D, g, J, Ḃη, m, the gripper's pose), finite differences of the pose, the literal
chain plant; the bundled reach converges in both continuous formulations.
"""

from pathlib import Path

import numpy as np
import pytest
from conftest import assert_converged, load_example_robot, pose_derivative, random_states
from test_robot_file import _compare_with_pinocchio

import drake_mm
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
ARMS = [f"{side}_{joint}" for side in "rl" for joint in (
    "shoulder_pan_joint", "shoulder_lift_joint", "upper_arm_roll_joint", "elbow_flex_joint", "forearm_roll_joint",
    "wrist_flex_joint", "wrist_roll_joint")]


@pytest.fixture(scope="module")
def pr2():
    return load_example_robot("pr2", "pr2_description")


def test_pr2_description(pr2):
    assert pr2.position_names == ["base_x", "base_y", "base_heading", "torso_lift_joint"] + ARMS
    assert pr2.num_constraints == 0 and pr2.num_actuators == 18 and pr2.plant_model.task_size == 6
    np.testing.assert_array_equal(pr2.configuration_kinematics(np.zeros(18)), np.eye(18))
    held = dict(pr2.description.arm_model.resolved_locked)
    assert held["head_tilt_joint"] == 0.5 and held["head_pan_joint"] == 0.0
    # The right gripper's tool frame at q = 0: ahead of the base, at the shoulders' height (the file's numbers).
    x, y, z = pr2.task_pose(np.zeros(18))[:3]
    assert 0.8 < x < 1.0 and -0.25 < y < -0.1 and 0.7 < z < 0.9


def test_pr2_matches_pinocchio(pr2, rng):
    _compare_with_pinocchio(pr2, rng, prismatic=[3])


def test_pr2_model_against_finite_differences_and_the_literal_chain(pr2, rng):
    dh = drake_mm.load_robot("pr2", plant_kind="dh")
    for q, eta in random_states(rng, pr2, 2):
        J_fd = [pose_derivative(pr2, q, e) for e in np.eye(pr2.num_positions)]
        np.testing.assert_allclose(pr2.task_jacobian(q), np.array(J_fd).T, atol=1e-8)
        np.testing.assert_allclose(dh.mass_matrix(q), pr2.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(dh.reduced_bias(q, eta), pr2.reduced_bias(q, eta), atol=1e-11)


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_pr2_reach_converges(pr2, formulation):
    scenario = load_scenario(ROOT / "diagrams" / "pr2.yaml", f"{{formulation: {formulation}}}")
    result = run_scenario(scenario)
    assert_converged(pr2, scenario, result)
    q = result.log["q"]
    assert q[-1, 0] > 0.5   # the base drove forward: the goal is 0.7 m ahead, beyond the arm's reach
    # the left arm, not in the task, stays near its start (the posture objective in the null space)
    assert np.abs(q[-1, 11:] - q[0, 11:]).max() < 0.2
