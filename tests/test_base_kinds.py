"""Base kinds beyond the paper's differential drive, through the same A(q)/S(q) machinery:
omnidirectional (k = 0), car-like (k = 2, steering joint), a user's A(q) (CustomConstraint),
and the differential drive's wheel speeds and torques."""

import re

import numpy as np
from conftest import coast, random_q
from paper_by_hand import hand_S   # a reference basis that turns with the heading (what a user knows)
import pytest
from pydrake.symbolic import Expression, Variable, Evaluate
from pydrake.systems.analysis import Simulator

import drake_mm
from drake_mm.model.constraints import CarLike, CustomConstraint, DifferentialDrive
from drake_mm.description.types import DescriptionError
from drake_mm.description.paths import bundled_robot_path
from drake_mm.model.loader import load_description
from drake_mm.model.robot import Robot
from drake_mm.model.plant_builder import literal_chain_pose
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

PAPER = bundled_robot_path("paper_5dof").read_text()


@pytest.fixture(scope="module")
def omni_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("robots") / "omni_5dof.yaml"
    path.write_text(PAPER.replace("name: paper_5dof", "name: omni_5dof")
                    .replace("kind: differential_drive", "kind: omnidirectional"))
    return path


@pytest.fixture(scope="module")
def omni_robot(omni_path):
    return drake_mm.load_robot(omni_path)


@pytest.fixture(scope="module")
def car_robot():
    return drake_mm.load_robot("car_like_6dof")


def _fd_along(fun, q, qdot, h=1e-6):
    return (fun(q + h * qdot) - fun(q - h * qdot)) / (2 * h)


def _check_model_against_finite_differences(robot, rng, steer=None):
    for _ in range(8):
        q = random_q(rng, robot.num_positions, steer)
        eta = rng.uniform(-1, 1, robot.num_actuators)
        S = robot.configuration_kinematics(q)
        A = robot.constraint_matrix(q)
        np.testing.assert_allclose(A.T @ S, 0.0, atol=1e-15)
        qdot = S @ eta
        # Ṡη and Ȧᵀq̇ along q̇ = Sη (η and q̇ held constant).
        np.testing.assert_allclose(robot.constraint.configuration_kinematics_rate(q, eta),
                                   _fd_along(robot.configuration_kinematics, q, qdot) @ eta, atol=1e-8)
        np.testing.assert_allclose(robot.constraint.constraint_rate_term(q, qdot),
                                   _fd_along(robot.constraint_matrix, q, qdot).T @ qdot, atol=1e-8)
        np.testing.assert_allclose(robot.actuator_velocities(q, qdot), eta, atol=1e-13)
        # J and Ḃη
        J_fd = np.stack([_fd_along(robot.task_pose, q, e) for e in np.eye(robot.num_positions)], axis=-1)
        np.testing.assert_allclose(robot.task_jacobian(q), J_fd, atol=1e-9)
        dB = _fd_along(robot.posture_kinematics, q, qdot)
        np.testing.assert_allclose(robot.posture_kinematics_bias(q, eta), dB @ eta, atol=1e-8)
        # m = Sᵀ(D Ṡη + C q̇ + g) with Ṡη by finite differences
        Sdot_eta = _fd_along(robot.configuration_kinematics, q, qdot) @ eta
        D = robot.mass_matrix(q)
        m = S.T @ (D @ Sdot_eta + robot.coriolis(q, qdot) + robot.gravity(q))
        np.testing.assert_allclose(robot.reduced_bias(q, eta), m, atol=1e-8)


def _coast(*args, **kwargs):
    """(q, q̇) of conftest.coast."""
    return coast(*args, **kwargs)[1:]


def _assert_energy_conserved(robot, q, qdot, constraint=None):
    c = robot.constraint if constraint is None else constraint
    energy = np.array([robot.kinetic_energy(a, b) for a, b in zip(q, qdot)])
    assert energy[0] > 0.1
    assert np.max(np.abs(energy - energy[0])) / energy[0] <= 1e-6
    if c.num_constraints:
        residual = np.array([c.constraint_matrix(a).T @ b for a, b in zip(q, qdot)])
        assert np.max(np.abs(residual)) <= 1e-8


# --- omnidirectional ------------------------------------------------------------------------

def test_omnidirectional_model(omni_robot, rng):
    assert omni_robot.num_constraints == 0 and omni_robot.num_actuators == 5
    assert omni_robot.velocity_names == ["d1_dot", "d2_dot", "theta3_dot", "theta4_dot", "theta5_dot"]
    q = random_q(rng, 5)
    assert omni_robot.constraint_matrix(q).shape == (5, 0)
    np.testing.assert_array_equal(omni_robot.configuration_kinematics(q), np.eye(5))
    np.testing.assert_array_equal(omni_robot.reduced_mass_matrix(q), omni_robot.mass_matrix(q))
    _check_model_against_finite_differences(omni_robot, rng)


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_omnidirectional_energy_is_conserved(omni_robot, formulation):
    q0 = np.array([0.1, -0.2, 0.4, 0.3, 0.6])
    eta0 = np.array([0.3, -0.4, 0.8, -0.5, 0.6])   # including a sideways velocity
    q, qdot = _coast(omni_robot.description, q0, eta0, formulation)
    _assert_energy_conserved(omni_robot, q, qdot)
    assert abs(q[-1, 1] - q[0, 1]) > 0.3


def _omni_scenario(omni_robot, omni_path):
    q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.6])
    goal = omni_robot.task_pose(q0) + np.array([0.0, 0.5, 0.4])   # sideways: no turning needed
    return load_scenario("paper_5dof", f"{{robot: {omni_path}, initial_positions: {q0.tolist()}, "
                                       f"initial_velocities: [0, 0, 0, 0, 0], reference: {{goal: {goal.tolist()}}}}}")


def test_omnidirectional_closed_loop_converges(omni_robot, omni_path):
    """Through the station and Simulator (run_scenario's summary fails for k = 0, see below)."""
    from drake_mm.sim.simulator import prepare_simulator
    from drake_mm.station.closed_loop import build_closed_loop
    scenario = _omni_scenario(omni_robot, omni_path)
    station = build_closed_loop(scenario)
    sim, monitor = prepare_simulator(station)
    sim.AdvanceTo(scenario.duration)
    log = monitor.log()
    assert log["eta"].shape[1] == 5 and log["constraint_residual"].shape[1] == 0
    assert np.linalg.norm(log["task_error"][-1]) < 1e-6
    assert np.max(np.linalg.norm(log["task_error"], axis=1)) > 1e-3
    assert abs(log["q"][-1, 1] - log["q"][0, 1]) > 0.1   # the base slid sideways


def test_omnidirectional_run_scenario_summary(omni_robot, omni_path):
    result = run_scenario(_omni_scenario(omni_robot, omni_path))
    assert result.summary["status"] == "ok", result.summary["reason"]
    assert result.summary["final_task_error_norm"] < 1e-6


# --- car-like -------------------------------------------------------------------------------

def test_car_like_constraint_annihilates_S_symbolically_and_numerically(rng):
    c = CarLike(6, ["x", "y", "phi", "delta", "t4", "t5"], wheelbase=0.3)
    v = [Variable(n) for n in ("x", "y", "phi", "delta", "t4", "t5")]
    qs = np.array([Expression(x) for x in v])
    with np.errstate(invalid="ignore"):   # numpy flags object-array products spuriously
        AtS = c.constraint_matrix(qs).T @ c.configuration_kinematics(qs)
    # Drake does not simplify trig identities; the front entry is sin δ − L cos δ tan δ / L.
    assert str(AtS[1, 0]).count("sin") + str(AtS[1, 0]).count("tan") > 0
    for _ in range(20):
        q = random_q(rng, 6, steer=3)
        env = dict(zip(v, q))
        np.testing.assert_allclose(Evaluate(AtS, env), 0.0, atol=1e-15)
        np.testing.assert_allclose(c.constraint_matrix(q).T @ c.configuration_kinematics(q), 0.0, atol=1e-15)
        assert np.linalg.matrix_rank(c.constraint_matrix(q)) == 2
        assert np.linalg.matrix_rank(c.configuration_kinematics(q)) == 4


def test_car_like_model(car_robot, rng):
    assert car_robot.num_constraints == 2 and car_robot.num_actuators == 4
    assert car_robot.velocity_names == ["v", "delta_dot", "theta4_dot", "theta5_dot"]
    assert car_robot.constraint.orthonormal_columns is False
    _check_model_against_finite_differences(car_robot, rng, steer=3)


def test_car_like_kinematics_of_the_steering_branch(car_robot, rng):
    car_dh = drake_mm.load_robot("car_like_6dof", plant_kind="dh")
    for _ in range(10):
        q = random_q(rng, 6, steer=3)
        x, y, phi, delta = q[:4]
        # The front wheel: at the front axle, turned by φ + δ; it does not move the arm.
        wheel = car_robot.plant.GetBodyByName("link_delta")
        car_robot.plant.SetPositions(car_robot._context, q)
        X_WW = wheel.EvalPoseInWorld(car_robot._context)
        np.testing.assert_allclose(X_WW.translation(), [x + 0.3 * np.cos(phi), y + 0.3 * np.sin(phi), 0.0975],
                                   atol=1e-14)
        R = X_WW.rotation().matrix()
        assert np.arctan2(R[1, 0], R[0, 0]) == pytest.approx(np.arctan2(np.sin(phi + delta), np.cos(phi + delta)))
        assert literal_chain_pose(car_robot.description, q)[4].IsNearlyEqualTo(X_WW, 1e-14)
        q2 = q.copy()
        q2[3] += 0.2
        np.testing.assert_allclose(car_robot.task_pose(q2), car_robot.task_pose(q), atol=1e-15)
        assert car_robot.task_jacobian(q)[:, 3].tolist() == [0.0, 0.0, 0.0]
        assert literal_chain_pose(car_robot.description, q)[-1].IsNearlyEqualTo(car_robot.end_effector_pose(q), 1e-14)
        # The literal DH plant agrees.
        assert car_dh.end_effector_pose(q).IsNearlyEqualTo(car_robot.end_effector_pose(q), 1e-12)
        np.testing.assert_allclose(car_dh.mass_matrix(q), car_robot.mass_matrix(q), atol=1e-12)
        # The front wheel really does not slip sideways along q̇ = S η.
        eta = rng.uniform(-1, 1, 4)
        qdot = car_robot.configuration_kinematics(q) @ eta
        front_velocity = np.array([qdot[0] - 0.3 * np.sin(phi) * qdot[2], qdot[1] + 0.3 * np.cos(phi) * qdot[2]])
        lateral = np.array([-np.sin(phi + delta), np.cos(phi + delta)])
        assert abs(front_velocity @ lateral) < 1e-14


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_car_like_energy_is_conserved(car_robot, formulation):
    q0 = np.array([0.1, -0.2, 0.4, 0.3, 0.3, 0.6])
    eta0 = np.array([0.5, 0.3, 0.8, -0.5])
    q, qdot = _coast(car_robot.description, q0, eta0, formulation, duration=1.5)
    _assert_energy_conserved(car_robot, q, qdot)
    assert abs(q[-1, 2] - q[0, 2]) > 0.3 and abs(q[-1, 3] - q[0, 3]) > 0.1   # it turned and steered


def test_car_like_closed_loop_converges_on_a_forward_goal(car_robot):
    """The RAC law of eq. 10 never steers by itself (B's δ̇ column is zero: steering acts on the
    task only through Ḃ), so a goal along the heading, with the arm taking up yaw, converges."""
    q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.6])
    goal = car_robot.task_pose(q0) + np.array([0.5, 0.0, 0.2])
    result = run_scenario(load_scenario("paper_5dof", f"{{robot: car_like_6dof, initial_positions: {q0.tolist()}, "
                                                      "initial_velocities: [0, 0, 0, 0], "
                                                      f"reference: {{goal: {goal.tolist()}}}}}"))
    assert result.summary["status"] == "ok", result.summary["reason"]
    assert result.summary["final_task_error_norm"] < 1e-6
    assert result.summary["max_constraint_residual"] < 1e-8


def test_car_like_description_is_validated():
    text = bundled_robot_path("car_like_6dof").read_text()
    with pytest.raises(DescriptionError, match="steering_joint"):
        load_description(text=text.replace("  steering_joint: delta\n", ""))
    with pytest.raises(DescriptionError, match="fourth DH row"):
        load_description(text=text.replace("steering_joint: delta", "steering_joint: theta4"))
    with pytest.raises(DescriptionError, match="alpha: 0 and a: 0"):
        load_description(text=text.replace("{name: delta,  type: revolute,  alpha: 0,     a: 0,",
                                           "{name: delta,  type: revolute,  alpha: 0,     a: 10,"))
    with pytest.raises(DescriptionError, match="only for a car_like"):
        load_description(text=PAPER.replace("  axle_track: 381", "  axle_track: 381\n  wheelbase: 300"))
    d = load_description("car_like_6dof")
    assert d.base.wheelbase == pytest.approx(0.3)


# --- a user's A(q) --------------------------------------------------------------------------

def _unicycle_A(q):
    """A(q) of the unicycle for float and AutoDiffXd arrays alike (dtype=q.dtype): exact rates."""
    A = np.zeros((5, 1), dtype=q.dtype)
    A[0, 0], A[1, 0] = np.sin(q[2]), -np.cos(q[2])
    return A


@pytest.mark.parametrize("basis", ["default", "heading"])
def test_custom_constraint_matches_differential_drive(paper_robot, rng, basis):
    desc = paper_robot.description
    custom = (CustomConstraint(_unicycle_A, 5) if basis == "default"
              else CustomConstraint(_unicycle_A, 5, velocity_names=paper_robot.velocity_names,
                                    reference_basis=hand_S))
    robot = Robot(desc, constraint=custom)
    assert robot.num_constraints == 1 and robot.num_actuators == 4
    dd = paper_robot
    for _ in range(10):
        q = random_q(rng, 5)
        if basis == "default":
            q[2] = rng.uniform(-1.2, 1.2)   # a fixed reference basis covers headings away from ±π/2
        S, S0 = robot.configuration_kinematics(q), dd.configuration_kinematics(q)
        np.testing.assert_allclose(robot.constraint_matrix(q).T @ S, 0.0, atol=1e-12)
        np.testing.assert_allclose(S.T @ S, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(S @ S.T, S0 @ S0.T, atol=1e-12)          # the same allowed motions
        B, B0 = robot.posture_kinematics(q), dd.posture_kinematics(q)
        np.testing.assert_allclose(B @ B.T, B0 @ B0.T, atol=1e-12)          # the same task velocities
        np.testing.assert_allclose(np.linalg.eigvalsh(robot.reduced_mass_matrix(q)),
                                   np.linalg.eigvalsh(dd.reduced_mass_matrix(q)), atol=1e-12)
        if basis == "heading":
            np.testing.assert_allclose(S, S0, atol=1e-12)
        # Free motion (τ = 0) is basis independent: q̈ = S η̇ + Ṡ η agrees.
        eta0 = rng.uniform(-1, 1, 4)
        qdot = S0 @ eta0
        qdd = []
        for r in (robot, dd):
            eta = r.actuator_velocities(q, qdot)
            np.testing.assert_allclose(r.configuration_kinematics(q) @ eta, qdot, atol=1e-12)
            eta_dot = np.linalg.solve(r.reduced_mass_matrix(q), -r.reduced_bias(q, eta))
            qdd.append(r.configuration_kinematics(q) @ eta_dot + r.constraint.configuration_kinematics_rate(q, eta))
        np.testing.assert_allclose(qdd[0], qdd[1], atol=1e-7)
        np.testing.assert_allclose(robot.constraint.constraint_rate_term(q, qdot),
                                   dd.constraint.constraint_rate_term(q, qdot), atol=1e-8)


def _unicycle_A_float_only(q):
    """_unicycle_A as a callable written for floats only (it raises TypeError on AutoDiffXd)."""
    return _unicycle_A(np.asarray(q, dtype=float))


@pytest.mark.parametrize("basis", ["default", "heading"])
def test_custom_constraint_rates_are_exact_through_autodiff(paper_robot, rng, basis):
    """With an A(q) that takes AutoDiffXd, Ṡη and Ȧᵀq̇ are exact: equal to the differential drive's
    analytic formulas to 1e-12 (same S for the heading basis) and to central differences of S(q)
    and A(q) along q̇ (the rule CustomConstraint used before) to 1e-6; a float-only A(q) falls back
    to differences and agrees too."""
    # The heading basis: the differential drive's own S(q), which runs on AutoDiffXd (a float-only
    # basis such as hand_S would send E's rate through differences).
    basis_kw = {} if basis == "default" else {"reference_basis": paper_robot.constraint.configuration_kinematics}
    exact = CustomConstraint(_unicycle_A, 5, **basis_kw)
    float_only = CustomConstraint(_unicycle_A_float_only, 5, **basis_kw)
    assert exact.exact_rates and not float_only.exact_rates
    dd = paper_robot.constraint
    for _ in range(10):
        q = random_q(rng, 5)
        if basis == "default":
            q[2] = rng.uniform(-1.2, 1.2)
        eta = rng.uniform(-1, 1, 4)
        S = exact.configuration_kinematics(q)
        qdot = S @ eta + 0.05 * exact.constraint_matrix(q)[:, 0]   # off the constraint too
        h = 1e-6
        S_fd = (exact.configuration_kinematics(q + h * S @ eta) - exact.configuration_kinematics(q - h * S @ eta)) / (2 * h)
        A_fd = (exact.constraint_matrix(q + h * qdot) - exact.constraint_matrix(q - h * qdot)) / (2 * h)
        Sdot_eta = exact.configuration_kinematics_rate(q, eta)
        np.testing.assert_allclose(Sdot_eta, S_fd @ eta, atol=1e-6)
        np.testing.assert_allclose(exact.constraint_rate_term(q, qdot), A_fd.T @ qdot, atol=1e-6)
        np.testing.assert_allclose(exact.constraint_rate_term(q, qdot), dd.constraint_rate_term(q, qdot), atol=1e-12)
        np.testing.assert_allclose(float_only.configuration_kinematics_rate(q, eta), Sdot_eta, atol=1e-7)
        if basis == "heading":   # S = the differential drive's S: the analytic Ṡη
            np.testing.assert_allclose(Sdot_eta, dd.configuration_kinematics_rate(q, eta), atol=1e-12)


def test_custom_constraint_refuses_a_basis_orthogonal_to_the_null_space():
    custom = CustomConstraint(_unicycle_A, 5)   # reference at φ = 0: forward is world x
    with pytest.raises(ValueError, match="reference basis"):
        custom.configuration_kinematics(np.array([0.0, 0.0, np.pi / 2, 0.0, 0.0]))
    with pytest.raises(ValueError, match="positions"):
        Robot(load_description("paper_5dof"), constraint=CustomConstraint(lambda q: np.zeros((4, 1)), 4))


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_custom_constraint_conserves_energy(paper_robot, formulation):
    custom = CustomConstraint(_unicycle_A, 5, reference_basis=hand_S)
    q0 = np.array([0.1, -0.2, 0.4, 0.3, 0.6])
    q, qdot = _coast(paper_robot.description, q0, np.array([0.4, -0.6, 0.8, -0.5]), formulation,
                     duration=0.5, constraint=custom)
    _assert_energy_conserved(paper_robot, q, qdot, custom)
    reference, _ = _coast(paper_robot.description, q0, np.array([0.4, -0.6, 0.8, -0.5]), formulation, duration=0.5)
    np.testing.assert_allclose(q[-1], reference[-1], atol=1e-6)


# --- wheels of the differential drive -------------------------------------------------------

def test_wheel_speeds_and_torques(paper_robot, rng):
    r, b = 0.0975, 0.381
    for _ in range(10):
        eta = rng.uniform(-1, 1, 4)
        tau = rng.uniform(-5, 5, 4)
        wl, wr = paper_robot.wheel_speeds(eta)
        # The wheels roll: their rim speeds are the base speed ∓ the turn at ±b/2.
        assert r * wl == pytest.approx(eta[0] - eta[1] * b / 2) and r * wr == pytest.approx(eta[0] + eta[1] * b / 2)
        tl, tr = paper_robot.wheel_torques(tau)
        assert tau[0] * eta[0] + tau[1] * eta[1] == pytest.approx(tl * wl + tr * wr, rel=1e-13, abs=1e-13)
        assert (tl + tr) / r == pytest.approx(tau[0]) and b * (tr - tl) / (2 * r) == pytest.approx(tau[1])
    assert DifferentialDrive.wheel_speeds([1.0, 0.0], 0.5, 1.0) == (2.0, 2.0)


def test_wheel_helpers_need_a_differential_drive_with_wheels(omni_robot):
    with pytest.raises(ValueError, match="differential_drive"):
        omni_robot.wheel_speeds(np.zeros(5))
    desc = load_description(text=re.sub(r"^  wheel_radius:.*\n", "", PAPER, flags=re.M))
    with pytest.raises(DescriptionError, match="wheel_radius"):
        Robot(desc).wheel_torques(np.zeros(4))
