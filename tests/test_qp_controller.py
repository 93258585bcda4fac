"""The task-space QP (systems/qp_controller.py) against the paper's cascade and against its own bounds.

Independent references: the RAC (eq. 10-11) and inverse dynamics (eq. 9) LeafSystems at the same fixed
inputs; the reduced dynamics M a + m = SᵀSτ (eq. 8) recomputed from the robot; the bounds themselves.
"""

import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

import drake_mm
from drake_mm.description.paths import bundled_robot_path
from drake_mm.description.types import DescriptionError
from drake_mm.scenario import ScenarioError, load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.model.plant_builder import add_robot
from drake_mm.model.plant_model import PlantModel
from drake_mm.scenario.controller_config import ControllerConfig
from drake_mm.systems.controllers import ReducedInverseDynamicsController, ResolvedAccelerationController
from drake_mm.systems.qp_controller import (POSITION_TIME_CONSTANT, TICK_INFEASIBLE, TICK_SOLVED, TICK_UNCONSTRAINED,
                                            QpLimits, TaskSpaceQpController)

Q0 = np.array([0.0, 0.0, 0.3, 0.5, -0.4])


@pytest.fixture(scope="module")
def paper():
    robot = drake_mm.load_robot("paper_5dof")
    plant = MultibodyPlant(time_step=0.0)
    handles = add_robot(plant, robot.description)
    plant.Finalize()
    return robot, plant, PlantModel(plant, handles, robot.description)


def _reference(robot, q, rng):
    """(r_d, ṙ_d, r̈_d) near r(q): an error, a rate and an acceleration to track."""
    r = robot.task_pose(q)
    return np.concatenate([r + rng.uniform(-0.1, 0.1, r.size), rng.uniform(-0.3, 0.3, r.size),
                           rng.uniform(-1, 1, r.size)])


def _eval(system, state, ref, port="actuation"):
    context = system.CreateDefaultContext()
    system.GetInputPort("reduced_state").FixValue(context, state)
    system.GetInputPort("task_reference").FixValue(context, ref)
    return system.GetOutputPort(port).Eval(context)


def _cascade_tau(paper, state, ref):
    robot, plant, plant_model = paper
    rac = ResolvedAccelerationController(plant, plant_model, ControllerConfig(), Q0)
    idc = ReducedInverseDynamicsController(plant, plant_model)
    a = _eval(rac, state, ref, "desired_acceleration")
    context = idc.CreateDefaultContext()
    idc.GetInputPort("reduced_state").FixValue(context, state)
    idc.GetInputPort("desired_acceleration").FixValue(context, a)
    return idc.GetOutputPort("actuation").Eval(context), a


def _states(robot, rng, count):
    for _ in range(count):
        q = Q0 + rng.uniform(-0.3, 0.3, 5)
        yield np.concatenate([q, rng.uniform(-0.5, 0.5, robot.num_actuators)])


def _acceleration(robot, state, tau):
    """a = η̇ from eq. 8: M a + m = SᵀS τ."""
    q, eta = state[:5], state[5:]
    S = robot.configuration_kinematics(q)
    return np.linalg.solve(robot.reduced_mass_matrix(q), S.T @ S @ tau - robot.reduced_bias(q, eta))


@pytest.mark.parametrize("solve_every_tick", [True, False])
def test_without_active_bounds_the_qp_is_the_paper_cascade(paper, rng, solve_every_tick):
    """Same redundancy resolution: τ of the QP (through OSQP, or its unconstrained optimum) equals
    ID + RAC's at random states, with bounds present but far away."""
    robot, plant, plant_model = paper
    far = QpLimits(torque_lower=np.full(4, -1e4), torque_upper=np.full(4, 1e4), velocity=np.full(4, 1e3),
                   position_lower=np.full(5, -1e3), position_upper=np.full(5, 1e3))
    qp = TaskSpaceQpController(plant, plant_model, ControllerConfig(), Q0, far, solve_every_tick=solve_every_tick)
    for state in _states(robot, rng, 5):
        ref = _reference(robot, state[:5], rng)
        tau_cascade, _ = _cascade_tau(paper, state, ref)
        tau = _eval(qp, state, ref)
        np.testing.assert_allclose(tau, tau_cascade, rtol=1e-6, atol=1e-6 * np.abs(tau_cascade).max())
        status = _eval(qp, state, ref, "qp_status")[0]
        assert status == (TICK_SOLVED if solve_every_tick else TICK_UNCONSTRAINED)


def test_an_active_torque_bound_holds_and_the_task_is_kept(paper, rng):
    """A bound on the heading's torque below what the cascade asks: the QP holds it and still meets B a = w
    (the paper robot's one redundant direction, φ̇ = −θ̇4, moves the heading's torque alone: M δa = (0, 0.265,
    0, 0) at Q0, so a bound on θ4's or θ5's torque cannot be met this way, only the heading's)."""
    robot, plant, plant_model = paper
    state = next(_states(robot, rng, 1))
    ref = _reference(robot, state[:5], rng)
    tau_cascade, a_cascade = _cascade_tau(paper, state, ref)
    bound = 0.5 * abs(tau_cascade[1])
    limits = QpLimits(torque_lower=np.array([-np.inf, -bound, -np.inf, -np.inf]),
                      torque_upper=np.array([np.inf, bound, np.inf, np.inf]))
    qp = TaskSpaceQpController(plant, plant_model, ControllerConfig(), Q0, limits)
    tau = _eval(qp, state, ref)
    assert _eval(qp, state, ref, "qp_status")[0] == TICK_SOLVED
    assert abs(tau[1]) <= bound + 1e-6
    a = _acceleration(robot, state, tau)
    B = robot.posture_kinematics(state[:5])
    np.testing.assert_allclose(B @ a, B @ a_cascade, atol=1e-6)   # the same task acceleration
    assert abs(tau[1] - tau_cascade[1]) > 0.1 * bound               # and a different τ: the bound acted


def test_a_position_bound_brakes_the_joint_and_the_base_turns_instead(paper, rng):
    """θ4 moving at 2 rad/s towards an upper limit 0.05 rad away: the QP's θ̈4 is at most the critically
    damped approach's ω²(hi − q) − 2ω q̇, and the task is kept: the heading takes over θ4's share (φ̇ and θ̇4
    move the end effector alike)."""
    robot, plant, plant_model = paper
    state = np.concatenate([Q0, [0.1, 0.0, 2.0, 0.0]])
    ref = _reference(robot, Q0, rng)
    upper = np.full(5, np.inf)
    upper[3] = Q0[3] + 0.05
    qp = TaskSpaceQpController(plant, plant_model, ControllerConfig(), Q0, QpLimits(position_upper=upper))
    tau = _eval(qp, state, ref)
    assert _eval(qp, state, ref, "qp_status")[0] == TICK_SOLVED
    a = _acceleration(robot, state, tau)
    omega = 1.0 / POSITION_TIME_CONSTANT
    bound = omega ** 2 * (upper[3] - Q0[3]) - 2 * omega * 2.0   # θ4 is q[3] = η[2]: Ṡη has no θ4 entry
    assert a[2] <= bound + 1e-6
    _, a_cascade = _cascade_tau(paper, state, ref)
    assert a_cascade[2] > bound + 1.0   # the cascade would drive on
    B = robot.posture_kinematics(Q0)
    np.testing.assert_allclose(B @ a, B @ a_cascade, atol=1e-6)
    assert a[1] - a_cascade[1] == pytest.approx(-(a[2] - a_cascade[2]), rel=1e-6)   # the heading took it


def test_bounds_that_cannot_all_hold_give_the_least_violating_task(paper, rng):
    """Torques all bounded to ±1e-3: no τ meets the task; the tick says infeasible and the bounds hold.
    Also θ4's torque bounded at half the cascade's: the task fixes it (above), so infeasible too."""
    robot, plant, plant_model = paper
    state = next(_states(robot, rng, 1))
    ref = _reference(robot, state[:5], rng)
    qp = TaskSpaceQpController(plant, plant_model, ControllerConfig(), Q0,
                               QpLimits(torque_lower=np.full(4, -1e-3), torque_upper=np.full(4, 1e-3)))
    tau = _eval(qp, state, ref)
    assert _eval(qp, state, ref, "qp_status")[0] == TICK_INFEASIBLE
    assert np.all(np.abs(tau) <= 1e-3 + 1e-7)
    tau_cascade, _ = _cascade_tau(paper, state, ref)
    bound = 0.5 * abs(tau_cascade[2])
    qp = TaskSpaceQpController(plant, plant_model, ControllerConfig(), Q0,
                               QpLimits(torque_lower=np.array([-np.inf, -np.inf, -bound, -np.inf]),
                                        torque_upper=np.array([np.inf, np.inf, bound, np.inf])))
    tau = _eval(qp, state, ref)
    assert _eval(qp, state, ref, "qp_status")[0] == TICK_INFEASIBLE and abs(tau[2]) <= bound + 1e-7


@pytest.mark.parametrize("limits, words", [
    (QpLimits(torque_lower=np.full(3, -1.0)), "torque_lower: expected 4 numbers"),
    (QpLimits(velocity=np.array([1.0, np.nan, 1.0, 1.0])), "velocity: expected 4 numbers (no NaN)"),
    (QpLimits(position_lower=np.ones(5), position_upper=np.zeros(5)), "position_lower: above position_upper"),
    (QpLimits(velocity=-np.ones(4)), "velocity: expected non-negative"),
])
def test_bad_limits_name_the_field(paper, limits, words):
    _, plant, plant_model = paper
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        TaskSpaceQpController(plant, plant_model, ControllerConfig(), Q0, limits)


# -- in a scenario: controller {kind: qp, rate} ----------------------------------------------------------------

def _limited_paper(tmp_path, actuators: str) -> Path:
    path = tmp_path / "paper_limited.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text() + "\nactuators:\n" + actuators)
    return path


def test_the_paper_example_under_the_qp_at_500_hz_converges():
    """controller {kind: qp}: sampled at its default 500 Hz (zero-order hold), the paper's line is tracked to
    the same final error as the continuous cascade's order (≤ 1e-6), one integrator step per period."""
    scenario = load_scenario("paper_5dof", "{controller: {kind: qp}}")
    result = run_scenario(scenario, replay=False)
    s = result.summary
    assert s["status"] == "ok" and s["final_task_error_norm"] < 1e-6
    assert s["steps"] >= 500 * scenario.duration   # the holds end a step at every sample
    # The samples: every step ends on a multiple of the 2 ms period.
    np.testing.assert_allclose(np.round(result.log["t"] / 0.002) * 0.002, result.log["t"], atol=1e-12)


def test_a_velocity_limit_the_qp_keeps_and_hands_to_the_base(tmp_path):
    """θ4's rate limited to 0.15 rad/s: the RAC clips its acceleration (the task loses), the QP bounds η over the
    next period and lets the heading, which moves the end effector alike, take θ4's share: both hold the limit
    (to the hold's 1e-5), the QP's peak task error is smaller."""
    robot = _limited_paper(tmp_path, "  velocity_limits: [1.0, 5.0, 0.15, 5.0]\n")
    peaks = {}
    for kind in ("rac", "qp"):
        result = run_scenario(load_scenario("paper_5dof", f"{{robot: {robot}, controller: {{kind: {kind}}}}}"),
                              replay=False)
        assert result.summary["status"] == "ok"
        assert np.abs(result.log["eta"][:, 2]).max() <= 0.15 * (1 + 1e-5)
        peaks[kind] = result.summary["peak_task_error_norm"]
    assert peaks["qp"] < 0.8 * peaks["rac"]


@pytest.mark.parametrize("text, words", [
    ("{controller: {kind: mpc}}", "controller.kind: unknown controller kind 'mpc'"),
    ("{controller: {rate: 0}}", "controller.rate: is 0"),
    ("{controller: {rate: -5}}", "controller.rate: is -5"),
    ("{controller: {rate: 1.0e6}}", "controller.rate: is 1e+06 Hz; expected at most 100000 Hz"),
    ("{controller: {kind: qp, null_space: {objective: manipulability}}}", "controller.null_space.objective"),
    ("{controller: {kind: qp, priority: [{name: xy, indices: [0, 1]}]}}", "controller.priority: is given with kind qp"),
])
def test_bad_controller_kinds_and_rates_are_one_line(text, words):
    with pytest.raises(ScenarioError, match=re.escape(words)):
        load_scenario("paper_5dof", text)


def test_a_joint_limit_the_rac_passes_the_qp_holds_and_the_task_is_kept(tmp_path):
    """θ4 limited to 0.35 rad (the paper example takes it to 0.408 under ID + RAC): the QP stops it at its
    limit, the heading taking over, and the line is still tracked to the end."""
    robot = tmp_path / "paper_theta4_limited.yaml"
    robot.write_text(bundled_robot_path("paper_5dof").read_text().replace(
        "a: 150, theta: 0,     d: 0}", "a: 150, theta: 0,     d: 0, limits: [-1.0, 0.35]}"))
    assert drake_mm.load_description(robot).position_limits()[1][3] == 0.35
    theta4, summary = {}, {}
    for kind in ("rac", "qp"):
        result = run_scenario(load_scenario("paper_5dof", f"{{robot: {robot}, controller: {{kind: {kind}}}}}"),
                              replay=False)
        assert result.summary["final_task_error_norm"] < 1e-6
        theta4[kind], summary[kind] = result.log["q"][:, 3].max(), result.summary
    assert theta4["rac"] > 0.40 and theta4["qp"] <= 0.35 + 1e-5
    # The summary reports it, whatever the controller: the RAC's run broke the limit, the QP's did not.
    assert summary["rac"]["status"] == "limit_exceeded" and "theta4" in summary["rac"]["reason"]
    assert summary["rac"]["max_position_limit_violation"] == pytest.approx(theta4["rac"] - 0.35, rel=1e-12)
    assert summary["qp"]["status"] == "ok" and summary["qp"]["max_position_limit_violation"] <= 1e-5
    assert (summary["qp"]["controller"], summary["qp"]["control_rate_hz"]) == ("qp", 500.0)
    assert (summary["rac"]["controller"], summary["rac"]["control_rate_hz"]) == ("rac", None)


def test_at_every_tick_of_the_paper_example_the_solved_qp_is_the_cascade():
    """The paper example at 500 Hz, once with ID + RAC and once with the QP solving every tick (OSQP, bounds
    present but far): the logged τ agree to 1e-6 relative at every tick."""
    from drake_mm.station.closed_loop import _sampled, build_closed_loop
    from drake_mm.station.station import make_station
    from drake_mm.sim.run import run_closed_loop

    cascade = run_scenario(load_scenario("paper_5dof", "{controller: {rate: 500}}"), replay=False)
    scenario = load_scenario("paper_5dof", "{controller: {rate: 500}}")
    station = make_station(scenario)
    far = QpLimits(torque_lower=np.full(4, -1e4), torque_upper=np.full(4, 1e4), velocity=np.full(4, 1e3),
                   position_lower=np.full(5, -1e3), position_upper=np.full(5, 1e3))
    qp = TaskSpaceQpController(station.controller_plant, station.controller_plant_model, scenario.controller,
                               station.q0, far, period=0.002, solve_every_tick=True)
    solved = run_closed_loop(build_closed_loop(scenario, controller=_sampled(qp, 500.0, ("actuation",)),
                                               station=station), replay=False)
    assert solved.summary["status"] == "ok" and solved.summary["steps"] == cascade.summary["steps"]
    tau, tau_cascade = solved.log["tau"], cascade.log["tau"]
    scale = np.abs(tau_cascade).max(axis=0)
    np.testing.assert_allclose(tau, tau_cascade, rtol=1e-6, atol=1e-6 * scale.max())


def _paper_joint_driven_at_its_limit(tmp_path, torque_limits: str) -> Path:
    """The paper robot with θ4 limited to [-1, 0.35] and the given torque limits."""
    path = tmp_path / "paper_theta4_torque_limited.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text().replace(
        "a: 150, theta: 0,     d: 0}", "a: 150, theta: 0,     d: 0, limits: [-1.0, 0.35]}")
        + f"\nactuators:\n  torque_limits: {torque_limits}\n")
    return path


def test_ticks_whose_bounds_cannot_all_hold_are_counted_in_the_summary(tmp_path):
    """θ4 starts 0.05 rad below its limit at 0.9 rad/s with its torque bounded to 0.05 N·m and the heading's
    to 2 N·m: too little to stop θ4 before the limit and keep the task, so the slack program runs: the
    summary counts those ticks, the bounds hold (torques at every step, the position limit) and the run
    ends ok. With the torques free no tick is infeasible."""
    counts = {}
    for name, limits in (("tight", "[100, 2, 0.05, 100]"), ("free", "[100, 100, 100, 100]")):
        robot = _paper_joint_driven_at_its_limit(tmp_path, limits)
        result = run_scenario(load_scenario("paper_5dof", f"{{robot: {robot}, duration: 0.3, initial_velocities: "
                                                          "[0, 0, 0.9, 0], controller: {kind: qp}}"), replay=False)
        s = result.summary
        assert s["status"] == "ok" and s["controller_failure"] is None and s["qp_ticks"] == 150
        assert np.all(np.abs(result.log["tau"]) <= np.array(eval(limits)) + 1e-6)
        assert s["max_position_limit_violation"] <= 1e-5
        counts[name] = s["qp_infeasible_ticks"]
    assert counts["tight"] > 5 and counts["free"] == 0


def test_a_solver_failure_is_one_line_in_the_summary_not_a_traceback(tmp_path):
    """Every torque bounded to 1e-3 while θ4 runs at 3 rad/s into its limit 0.05 rad away: the bounds alone
    cannot all hold (no τ stops the joint), so even the slack program has no solution. The run goes on with
    the clipped unconstrained τ and the summary says so in one line (`controller_failure`), not a traceback,
    and the position breach it causes names the failure."""
    robot = _paper_joint_driven_at_its_limit(tmp_path, "[0.001, 0.001, 0.001, 0.001]")
    s = run_scenario(load_scenario("paper_5dof", f"{{robot: {robot}, duration: 0.1, initial_velocities: "
                                                 "[0, 0, 3.0, 0], controller: {kind: qp}}"), replay=False).summary
    assert s["exception"] is None and s["status"] == "limit_exceeded"
    assert "the QP's solvers failed" in s["reason"]
    line = s["controller_failure"]
    assert "\n" not in line and line.startswith("the QP's solvers failed at 50 of 50 ticks (first at t = 0 s: "
                                                "kInfeasibleConstraints"), line


# -- the differential drive's wheel envelope --------------------------------------------------------------------

def _paper_with_wheel_limits(tmp_path, speed: float, torque: float) -> Path:
    path = tmp_path / "paper_wheel_limits.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text().replace(
        "  axle_track: 381 ", f"  wheel_speed_limit: {speed}\n  wheel_torque_limit: {torque}\n  axle_track: 381 "))
    return path


def test_the_wheel_maps_are_the_robots_wheel_speeds_and_torques(paper, rng):
    from drake_mm.systems.qp_controller import wheel_maps
    robot, _, plant_model = paper
    W, T = wheel_maps(plant_model.constraint, robot.description, 4)
    for _ in range(3):
        eta, tau = rng.uniform(-1, 1, 4), rng.uniform(-10, 10, 4)
        np.testing.assert_allclose(W @ eta, robot.wheel_speeds(eta), rtol=1e-14)
        np.testing.assert_allclose(T @ tau, robot.wheel_torques(tau), rtol=1e-14)


def test_the_rac_breaks_the_wheel_envelope_and_the_qp_holds_it(tmp_path):
    """The paper example takes the right wheel to 3.27 rad/s and 0.944 N·m; with the envelope at 3 rad/s and
    0.85 N·m the RAC (which does not know it) breaks both and says so, the QP holds both (speed to the sampling's
    1e-6, torque to the solver's) and still tracks the line."""
    robot = _paper_with_wheel_limits(tmp_path, 3.0, 0.85)
    summary = {}
    for kind in ("rac", "qp"):
        result = run_scenario(load_scenario("paper_5dof", f"{{robot: {robot}, controller: {{kind: {kind}, "
                                                          "rate: 500}}"), replay=False)
        summary[kind] = s = result.summary
        assert s["final_task_error_norm"] < 1e-6
        speed = np.abs(result.log["wheel_speeds"]).max() - 3.0
        assert s["max_wheel_speed_limit_violation"] == pytest.approx(max(speed, 0.0), abs=1e-12)
    rac, qp = summary["rac"], summary["qp"]
    assert rac["status"] == "limit_exceeded" and "right wheel's speed" in rac["reason"]
    assert rac["max_wheel_speed_limit_violation"] > 0.2 and rac["max_wheel_torque_limit_violation"] > 0.05
    assert qp["status"] == "ok"
    assert qp["max_wheel_speed_limit_violation"] < 1e-6 and qp["max_wheel_torque_limit_violation"] < 1e-8


@pytest.mark.parametrize("field, value, words", [
    ("wheel_speed_limit", "-1.0", "base.wheel_speed_limit: is -1.0; expected a positive number"),
    ("wheel_torque_limit", ".nan", "base.wheel_torque_limit: is nan; expected a finite number"),
    ("wheel_torque_limit", "0", "base.wheel_torque_limit: is 0.0; expected a positive number"),
])
def test_bad_wheel_limits_name_the_field(tmp_path, field, value, words):
    path = tmp_path / "paper_bad_wheels.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text().replace("  axle_track: 381 ",
                                                                          f"  {field}: {value}\n  axle_track: 381 "))
    with pytest.raises(DescriptionError, match=re.escape(words)):
        drake_mm.load_description(path)


def test_wheel_limits_without_wheel_geometry_name_the_field(tmp_path):
    path = tmp_path / "paper_no_track.yaml"
    text = bundled_robot_path("paper_5dof").read_text()
    path.write_text(re.sub(r"  axle_track: 381.*\n", "  wheel_speed_limit: 3.0\n", text))
    with pytest.raises(DescriptionError, match=re.escape(
            "base.wheel_speed_limit: needs base.wheel_radius and base.axle_track")):
        drake_mm.load_description(path)


def test_the_active_set_solution_is_the_qp_optimum_from_a_solver(rng):
    """The fast path of a tick with active bounds (an active-set method certified by the KKT conditions)
    against Clarabel on the same program: min ½|a − z|² s.t. B a = w, lower ≤ C a ≤ upper, at random
    programs whose unconstrained optimum breaks some rows. Where it gives an answer, that answer is feasible
    and costs no more than the solver's optimum (so it is the optimum); it answers every feasible one drawn
    here (else OSQP would solve the tick) and claims none of the infeasible ones."""
    from types import SimpleNamespace
    from pydrake.solvers import ClarabelSolver, MathematicalProgram
    from drake_mm.systems.qp_controller import _active_set_solution
    answered = feasible = 0
    for _ in range(40):
        m, p, rows = 6, 3, 8
        z, B, w = rng.normal(size=m), rng.normal(size=(p, m)), rng.normal(size=p)
        C = rng.normal(size=(rows, m))
        a0 = z + np.linalg.pinv(B) @ (w - B @ z)              # the unconstrained optimum
        Ca = C @ a0
        lower, upper = Ca - rng.uniform(-0.5, 1.0, rows), Ca + rng.uniform(-0.5, 1.0, rows)
        lower, upper = np.minimum(lower, upper), np.maximum(lower, upper)
        lower[rng.uniform(size=rows) < 0.3] = -np.inf
        prog = MathematicalProgram()
        a = prog.NewContinuousVariables(m)
        prog.AddQuadraticCost(np.eye(m), -z, a, is_convex=True)
        prog.AddLinearEqualityConstraint(B, w, a)
        prog.AddLinearConstraint(C, lower, upper, a)
        result = ClarabelSolver().Solve(prog)
        solved = _active_set_solution(z, B, w, SimpleNamespace(C=C, lower=lower, upper=upper), a0)
        if not result.is_success():
            assert solved is None   # no feasible point: the method must not claim one
            continue
        feasible += 1
        if solved is not None:   # feasible, and no worse than the solver's optimum: the optimum (strictly convex)
            answered += 1
            np.testing.assert_allclose(B @ solved, w, atol=1e-9)
            assert np.all(C @ solved <= upper + 1e-9) and np.all(C @ solved >= lower - 1e-9)
            cost = lambda x: 0.5 * np.sum((x - z) ** 2)   # noqa: E731
            assert cost(solved) <= cost(result.GetSolution(a)) + 1e-9
            np.testing.assert_allclose(solved, result.GetSolution(a), atol=1e-5)   # Clarabel's interior-point accuracy
    assert feasible >= 10 and answered == feasible   # up to 3 active rows of 8, as drawn here


def test_the_qp_runs_on_the_discrete_contact_plant_with_its_ticks_counted():
    """The QP sampled on formulation contact's discrete plant (it failed at t = 0 there: its tick counters'
    NaN read as the plant's state; see also test_station's non-finite controller state)."""
    result = run_scenario(load_scenario("paper_5dof", "{formulation: contact, duration: 1.0, controller: {kind: qp}}"),
                          replay=False)
    s = result.summary
    assert s["status"] == "ok", s["reason"]
    assert s["qp_ticks"] == 500 and s["controller_failure"] is None
    assert s["final_task_error_norm"] < 1e-2   # tracking the line mid-motion (1 s of 5), wheels on a floor


def test_position_bounds_are_the_damper_unless_a_joint_closes_too_fast_to_stop():
    from drake_mm.systems.qp_controller import POSITION_TIME_CONSTANT, position_acceleration_bounds
    omega = 1.0 / POSITION_TIME_CONSTANT
    lo, hi = np.array([-1.0]), np.array([1.0])
    q, slow = np.array([0.9]), np.array([0.5 * omega * 0.1])   # closing on hi at half ω·e
    lower, upper = position_acceleration_bounds(q, slow, lo, hi)
    np.testing.assert_allclose(upper, omega ** 2 * 0.1 - 2 * omega * slow, atol=1e-12)   # the damper's
    fast = np.array([5 * omega * 0.1])
    _, upper = position_acceleration_bounds(q, fast, lo, hi)
    np.testing.assert_allclose(upper, -fast ** 2 / (2 * 0.1))   # brake at ė²/2e: stops exactly at the limit
    rng = np.random.default_rng(3)
    q, qdot = rng.uniform(-1.2, 1.2, 1000), rng.uniform(-50, 50, 1000)
    lower, upper = position_acceleration_bounds(q, qdot, -np.ones(1000), np.ones(1000))
    assert np.all(lower <= upper)


@pytest.mark.parametrize("speed", [3.0, 6.0])
def test_a_joint_closing_on_its_limit_faster_than_the_damper_stops_it_is_braked_at_the_limit(speed):
    """θ4 starts 0.05 rad below its limit at 3 or 6 rad/s (60 or 120 ω·e): the damper alone let it
    through by 0.021 and 0.072 rad."""
    text = f"{{duration: 0.6, controller: {{kind: qp}}, initial_velocities: [0, 0, {speed}, 0]}}"
    result = run_scenario(load_scenario("paper_5dof_joint_limit", text), replay=False)
    s = result.summary
    assert s["status"] == "ok", s["reason"]
    assert result.log["q"][:, 3].max() <= 0.35 + 1e-5 and s["controller_failure"] is None
