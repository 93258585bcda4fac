"""The closed loop against physics and analysis: energy, constraint residual,
the analytic error dynamics of eq. 10, and two formulations that must agree."""

import numpy as np
import pytest
from conftest import coast

from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

Q0 = np.array([0.1, -0.2, 0.4, 0.3, 0.6])
ETA0 = np.array([0.4, -0.6, 0.8, -0.5])


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_constraint_forces_do_no_work(paper_robot, formulation):
    t, q, qdot = coast(paper_robot.description, Q0, ETA0, formulation, duration=3.0)
    energy = np.array([paper_robot.kinetic_energy(qi, vi) for qi, vi in zip(q, qdot)])
    residual = np.array([paper_robot.constraint_residual(qi, vi)[0] for qi, vi in zip(q, qdot)])
    assert t[-1] == pytest.approx(3.0)
    assert energy[0] > 0.5   # it really moves
    assert np.max(np.abs(energy - energy[0])) / energy[0] <= 1e-6
    assert np.max(np.abs(residual)) <= 1e-9
    # The base really turned and drove: not a trivially still robot.
    assert abs(q[-1, 2] - q[0, 2]) > 0.5 and np.hypot(*(q[-1, :2] - q[0, :2])) > 0.3


def _analytic_error(t, e0, edot0, k0, k1, jumps):
    """Solution of ë + k1 ė + k0 e = 0 (real roots), with ė jumping by jumps[t_j] at t_j."""
    def flow(e, edot, dt):
        disc = k1 * k1 - 4 * k0
        if abs(disc) < 1e-12:
            lam = -k1 / 2
            c1, c2 = e, edot - lam * e
            x = np.exp(lam * dt)
            return (c1 + c2 * dt) * x, (c2 + lam * (c1 + c2 * dt)) * x
        l1, l2 = (-k1 + np.sqrt(disc)) / 2, (-k1 - np.sqrt(disc)) / 2
        c1 = (edot - l2 * e) / (l1 - l2)
        c2 = e - c1
        return c1 * np.exp(l1 * dt) + c2 * np.exp(l2 * dt), l1 * c1 * np.exp(l1 * dt) + l2 * c2 * np.exp(l2 * dt)

    out = []
    for ti in t:
        e, edot, t_prev = e0, edot0, 0.0
        for tj, jump in jumps:
            if tj < ti:
                e, edot = flow(e, edot, tj - t_prev)
                edot, t_prev = edot + jump, tj
        out.append(flow(e, edot, ti - t_prev)[0])
    return np.array(out)


def test_task_error_follows_the_analytic_error_dynamics(paper_robot):
    """No damping (threshold 0), B full rank: e(t) is the solution of eq. 10, jump in ė included."""
    start = paper_robot.task_pose(Q0) + np.array([0.03, -0.02, 0.05])   # e(0) ≠ 0
    goal = start + np.array([0.6, 0.3, 0.4])
    T = 2.0
    text = (f"{{initial_positions: {Q0.tolist()}, initial_velocities: {ETA0.tolist()}, duration: 3.5, "
            f"reference: {{start: {start.tolist()}, goal: {goal.tolist()}, duration: {T}}}, "
            "controller: {K0: [16, 16, 16], K1: [10, 8, 12], damped_least_squares: {threshold: 0.0}}, "
            "simulator_config: {accuracy: 1e-10}, log_period: 0.02}")
    result = run_scenario(load_scenario("paper_5dof", text))
    assert result.summary["status"] == "ok"
    log = result.log
    sigma_min = [np.linalg.svd(paper_robot.posture_kinematics(q), compute_uv=False)[-1] for q in log["q"]]
    assert min(sigma_min) > 0.05   # full row rank all along
    v_line = (goal - start) / T
    e0 = start - paper_robot.task_pose(Q0)
    edot0 = v_line - paper_robot.posture_kinematics(Q0) @ ETA0
    for i, (k0, k1) in enumerate(zip([16, 16, 16], [10, 8, 12])):
        expected = _analytic_error(log["t"], e0[i], edot0[i], k0, k1, [(T, -v_line[i])])
        np.testing.assert_allclose(log["task_error"][:, i], expected, atol=1e-6, err_msg=f"component {i}")
    # The jump matters: without it the prediction is off by far more than the tolerance.
    no_jump = _analytic_error(log["t"], e0[0], edot0[0], 16, 10, [])
    assert np.max(np.abs(log["task_error"][:, 0] - no_jump)) > 1e-2


def test_projection_and_reduced_formulations_agree():
    text = "duration: 2.0, simulator_config: {accuracy: 1e-10}, log_period: 0.05"
    a = run_scenario(load_scenario("paper_5dof", f"{{{text}}}"))
    b = run_scenario(load_scenario("paper_5dof", f"{{formulation: reduced, {text}}}"))
    assert a.summary["formulation"] == "projection" and b.summary["formulation"] == "reduced"
    np.testing.assert_array_equal(a.log["t"], b.log["t"])
    assert np.max(np.abs(a.log["q"][-1] - a.log["q"][0])) > 0.3   # the robot moved
    np.testing.assert_allclose(a.log["q"], b.log["q"], atol=1e-6)
    np.testing.assert_allclose(a.log["eta"], b.log["eta"], atol=1e-6)
    np.testing.assert_allclose(a.log["tau"], b.log["tau"], atol=1e-5)


def test_paper_example_at_default_accuracy(paper_run):
    result = paper_run
    s = result.summary
    assert s["status"] == "ok" and s["sim_time_s"] == 10.0
    assert s["final_task_error_norm"] <= 1e-6
    assert s["max_constraint_residual"] <= 1e-8
    # A lower bound too: the integrator's step-end drift (6.2e-9 measured), which the drift correction
    # removes within the next step but cannot prevent, is reported as the log holds it.
    assert s["max_constraint_residual"] > 1e-9
    assert s["max_constraint_residual"] == float(np.max(np.abs(result.log["constraint_residual"])))
    assert s["peak_task_error_norm"] > 1e-3   # the reference is not trivially met


# Goals relative to the start pose of the paper scenario.
MOVES = {"forward": [0.5, 0, 0], "lateral": [0, 0.5, 0], "backward": [-0.5, 0, 0], "rotating": [0, 0, 1.6],
         "lateral_far": [0, 2.0, 0], "backward_far": [-2.0, 0, 0]}


# Manipulability alone lets the arm fold on 2 m moves (it still converges, with θ4 past π);
# the posture objective is the one for long moves, so those run with it only.
CASES = [(move, "posture") for move in MOVES] + [("lateral", "manipulability"), ("rotating", "manipulability")]


@pytest.mark.parametrize("move,objective", CASES)
def test_references_in_every_direction_complete(paper_robot, move, objective):
    q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.6])
    goal = paper_robot.task_pose(q0) + np.array(MOVES[move])
    result = run_scenario(load_scenario("paper_5dof", f"{{reference: {{goal: {goal.tolist()}}}, "
                                                      f"controller: {{null_space: {{objective: {objective}}}}}}}"))
    assert result.summary["status"] == "ok", result.summary["reason"]
    assert result.summary["final_task_error_norm"] < 1e-6
    assert np.max(np.abs(result.log["tau"])) < 100


def test_plain_pseudo_inverse_fails_on_a_lateral_goal(paper_robot, singular_lateral_run):
    """Why redundancy resolution is needed: without it θ4 runs to π/2 and B becomes singular."""
    q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.6])
    goal = paper_robot.task_pose(q0) + np.array([0, 0.5, 0])
    np.testing.assert_allclose(goal, [0.248, 0.676, 0.9], atol=5e-4)   # SINGULAR_LATERAL's goal, to 3 digits
    s, q = singular_lateral_run.summary, singular_lateral_run.log["q"]
    # The run stops during the line (5 s), as the integrator's step collapses at cos θ4 = 0.
    assert s["status"] == "failed" and "step smaller than minimum" in s["reason"], s["reason"]
    assert s["failure_time_s"] < 5.0
    assert abs(q[-1, 3] - np.pi / 2) < 0.01
    assert np.linalg.svd(paper_robot.posture_kinematics(q[-1]), compute_uv=False)[-1] < 0.01
