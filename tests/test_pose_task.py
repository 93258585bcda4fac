"""Task kind 'pose' (p = 6): r = (p_WE, roll-pitch-yaw of R_WE), J = (J_v; J_ω) in world,
J̇q̇ = the spatial bias acceleration, orientation error log(R_d R_eᵀ), closed loop."""

import math

import numpy as np
import pytest
from conftest import along, pose_derivative, random_q, random_states
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix

import drake_mm
from drake_mm.model.robot import orientation_error
from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario


@pytest.fixture(scope="module")
def puma():
    return drake_mm.load_robot("puma560_diffdrive")


def test_sizes_and_names(puma):
    assert puma.plant_model.task_size == 6
    assert puma.task_names == ["x_e", "y_e", "z_e", "roll_e", "pitch_e", "yaw_e"]
    assert puma.task_units == ["m", "m", "m", "rad", "rad", "rad"]
    q = random_q(np.random.default_rng(1), 9)
    X = puma.end_effector_pose(q)
    r = puma.task_pose(q)
    np.testing.assert_allclose(r[:3], X.translation(), atol=1e-15)
    assert RollPitchYaw(r[3:]).ToRotationMatrix().IsNearlyEqualTo(X.rotation(), 1e-12)


def test_pose_jacobian_against_finite_differences(puma, rng):
    """Translational rows: ∂p/∂q; rotational rows: log(R(q + h e_i) R(q − h e_i)ᵀ) / 2h."""
    for _ in range(8):
        q = random_q(rng, 9)
        J = puma.task_jacobian(q)
        assert J.shape == (6, 9)
        for i, e in enumerate(np.eye(9)):
            np.testing.assert_allclose(J[:, i], pose_derivative(puma, q, e), atol=1e-8)


def test_pose_bias_acceleration_against_finite_differences(puma, rng):
    """J̇q̇ = d/dt (J(q) q̇) at constant q̇, and Ḃη = d/dt (B η) along q̇ = S η."""
    for q, eta in random_states(rng, puma, 8):
        qdot = puma.configuration_kinematics(q) @ eta
        puma._set(q, qdot)
        Jdot_qdot = puma.plant_model.task_jacobian_rate_term(puma._context)
        np.testing.assert_allclose(Jdot_qdot, along(puma.task_jacobian, q, qdot) @ qdot, atol=1e-7)
        dB = along(puma.posture_kinematics, q, qdot)
        np.testing.assert_allclose(puma.posture_kinematics_bias(q, eta), dB @ eta, atol=1e-7)


def test_orientation_error_is_the_rotation_for_large_angles(puma, rng):
    for _ in range(10):
        rpy_e = rng.uniform(-1.2, 1.2, 3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        for angle in (1e-3, 0.5, 2.0, math.radians(170), math.radians(179)):
            R_d = RotationMatrix(AngleAxis(angle, axis)) @ RollPitchYaw(rpy_e).ToRotationMatrix()
            e = orientation_error(RollPitchYaw(R_d).vector(), rpy_e)
            np.testing.assert_allclose(e, angle * axis, atol=1e-9)   # axis·angle, in world
            r_d = np.concatenate([[1.0, 2.0, 3.0], RollPitchYaw(R_d).vector()])
            r = np.concatenate([[0.5, 2.5, 3.0], rpy_e])
            np.testing.assert_allclose(puma.task_error(r_d, r), np.concatenate([[0.5, -0.5, 0.0], angle * axis]),
                                       atol=1e-9)


def test_orientation_error_is_continuous(puma):
    """No jumps from the RPY parametrisation: across the yaw wrap (±180°), along a sweep to 179°."""
    e = orientation_error([0.0, 0.0, math.radians(179)], [0.0, 0.0, math.radians(-179)])
    np.testing.assert_allclose(e, [0.0, 0.0, math.radians(-2)], atol=1e-12)
    e = orientation_error([math.pi, 0.0, 0.0], [-math.pi + 1e-3, 0.0, 0.0])   # the roll wrap
    assert np.linalg.norm(e) == pytest.approx(1e-3, abs=1e-9)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    rpy_e = np.array([0.3, -0.4, 2.9])
    R_e = RollPitchYaw(rpy_e).ToRotationMatrix()
    angles = np.linspace(0.0, math.radians(179), 400)
    errors = np.array([orientation_error(RollPitchYaw(RotationMatrix(AngleAxis(a, axis)) @ R_e).vector(), rpy_e)
                       for a in angles])
    steps = np.linalg.norm(np.diff(errors, axis=0), axis=1)
    assert steps.max() <= 1.01 * (angles[1] - angles[0])
    np.testing.assert_allclose(np.linalg.norm(errors, axis=1), angles, atol=1e-9)


def test_reference_rates_are_world_angular_velocity_and_acceleration(puma, rng):
    h = 1e-6
    for _ in range(5):
        r, rdot, rddot = rng.uniform(-1, 1, (3, 6))
        v, a = puma.plant_model.task_reference_rates(r, rdot, rddot)
        np.testing.assert_array_equal(v[:3], rdot[:3])   # the position part is untouched
        np.testing.assert_array_equal(a[:3], rddot[:3])
        np.testing.assert_allclose(v[3:], RollPitchYaw(r[3:]).CalcAngularVelocityInParentFromRpyDt(rdot[3:]),
                                   atol=1e-15)
        # α_d = d/dt ω_d along rpy(t) = rpy + t ṙpy + t²/2 r̈py
        w = [RollPitchYaw(r[3:] + s * rdot[3:]).CalcAngularVelocityInParentFromRpyDt(rdot[3:] + s * rddot[3:])
             for s in (h, -h)]
        np.testing.assert_allclose(a[3:], (w[0] - w[1]) / (2 * h), atol=1e-8)


def test_scenario_sizes_follow_the_task_kind():
    with pytest.raises(ScenarioError, match="controller.K0"):
        load_scenario("puma560_omni", "{controller: {K0: [1, 1, 1]}}")
    with pytest.raises(ScenarioError, match="reference.goal"):
        load_scenario("puma560_omni", "{reference: {goal: [1, 0, 1]}}")
    with pytest.raises(ScenarioError, match="reference.goal"):
        load_scenario("paper_5dof", "{reference: {goal: [1, 0, 1, 0, 0, 0]}}")


def test_closed_loop_reaches_a_pose_goal_from_a_large_orientation_error():
    """The reference starts 0.1 m and ~150° away from f(q0) and holds the goal: the exact
    log-map error turns the tool the short way round and converges."""
    robot = drake_mm.load_robot("puma560_diffdrive")
    q0 = np.array([0, 0, 0, 0, math.pi / 4, -math.pi / 2, 0, math.pi / 4, 0])
    R0 = robot.end_effector_pose(q0).rotation()
    axis = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    goal_R = RotationMatrix(AngleAxis(math.radians(150), axis)) @ R0
    goal = np.concatenate([robot.end_effector_pose(q0).translation() + [0.1, 0.05, -0.05],
                           RollPitchYaw(goal_R).vector()])
    text = (f"{{reference: {{start: {goal.tolist()}, goal: {goal.tolist()}, duration: 1.0}}, duration: 6.0, "
            "controller: {K0: [9, 9, 9, 9, 9, 9], K1: [6, 6, 6, 6, 6, 6]}}")
    result = run_scenario(load_scenario("puma560_diffdrive", text))
    s = result.summary
    assert s["status"] == "ok", s["reason"]
    err = result.log["task_error"]
    assert np.linalg.norm(err[0, 3:]) == pytest.approx(math.radians(150), abs=1e-6)
    assert s["final_task_error_norm"] < 1e-4
    assert s["max_constraint_residual"] < 1e-7
    assert np.all(np.isfinite(result.log["r"]))


def test_pose_error_rows_are_labelled_as_the_axis_angle_they_are(tmp_path, monkeypatch):
    """r holds roll/pitch/yaw, but r̃'s last rows are log(R_d R_eᵀ): the plot and summary say so."""
    from drake_mm.viz import plots
    robot = drake_mm.load_robot("puma560_diffdrive")
    assert robot.task_error_names == ["x_e", "y_e", "z_e", "axis_angle_x", "axis_angle_y", "axis_angle_z"]
    assert drake_mm.load_robot("paper_5dof").task_error_names == ["x_e", "y_e", "psi_e"]
    labels = {}
    plot = plots.plot_posture_error

    def spy(out_dir, t, error, names, units, title):
        labels["names"] = list(names)
        return plot(out_dir, t, error, names, units, title)
    monkeypatch.setattr(plots, "plot_posture_error", spy)
    result = run_scenario(load_scenario("puma560_diffdrive", "{duration: 0.05}"), tmp_path, replay=False)
    assert labels["names"] == robot.task_error_names
    assert result.summary["task_error_names"] == robot.task_error_names
    assert result.summary["task_names"] == robot.task_names   # r itself is still (x, y, z, roll, pitch, yaw)
    assert (tmp_path / "posture_error.png").stat().st_size > 1000
