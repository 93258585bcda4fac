"""The per-step log evaluated after the run (sim/log.StepRecorder records (t, x) at every step end)
equals the log of a run that reads every port at every step, bit for bit, and so does the summary;
the constraint's drift distance ∫|Aᵀq̇|dt is the trapezoid over the steps."""

import numpy as np
import pytest

from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.log import drift_distance, peak_error_norm
from drake_mm.sim.outcome import RunOutcome
from drake_mm.sim.simulator import FIRST_SAME_AS_LAST, advance, gather, prepare_simulator
from drake_mm.station.closed_loop import build_closed_loop
from tests.test_outputs_observe import SCENARIOS

# runge_kutta3 is not first-same-as-last: its monitor records the states and the log is
# evaluated after the run (the path under test); the eager run reads the ports at every step.
LAZY = "simulator_config: {integration_scheme: runge_kutta3}"
CASES = ([(name, f"{{duration: 0.3, formulation: {f}, {LAZY}}}") for name in SCENARIOS
          for f in ("projection", "reduced")]
         + [  # across the line reference's end (a segment switch at t = 5 s), a sampled controller, contact
             ("paper_5dof", f"{{duration: 5.5, {LAZY}, reference: {{duration: 5.0}}}}"),
             ("paper_5dof", f"{{duration: 1.0, {LAZY}, reference: {{kind: waypoints, points: [[0.8, 0.4, 0.7], "
                            f"[0.9, 0.2, 0.6]], durations: [0.4, 0.4]}}}}"),
             ("paper_5dof", f"{{duration: 0.5, {LAZY}, controller: {{rate: 200.0}}}}"),
             ("paper_5dof", f"{{duration: 0.2, formulation: contact, {LAZY}}}"),
             # the controller's model is not the plant's: r and B η row by row from the simulated robot
             *[("paper_5dof", f"{{duration: 0.5, formulation: {f}, {LAZY}, model_mismatch: {{mass_scale: [1.2]}}}}")
               for f in ("projection", "reduced")],
         ])


def _run(station, eager: bool):
    simulator, monitor = prepare_simulator(station, eager_log=eager)
    outcome, wall = advance(simulator, station.scenario.duration)
    facts, per_step, log = gather(station, simulator, monitor, outcome, wall)
    return outcome, facts, per_step, log


@pytest.mark.parametrize("scenario,text", CASES)
def test_the_log_evaluated_after_the_run_equals_reading_every_port_at_every_step(scenario, text):
    station = build_closed_loop(load_scenario(scenario, text))
    assert station.scenario.simulator_config.integration_scheme not in FIRST_SAME_AS_LAST
    outcome, facts, per_step, log = _run(station, eager=False)
    eager_outcome, eager_facts, eager_per_step, eager_log = _run(station, eager=True)
    assert outcome.status == eager_outcome.status == "ok", outcome.reason
    assert len(per_step["t"]) > 5 and per_step.keys() == eager_per_step.keys()
    for key, value in eager_per_step.items():
        assert np.array_equal(per_step[key], value), key
    for key, value in eager_log.items():
        assert np.array_equal(log[key], value), key
    # r from the evaluation's model at the state is the Robot API's f(q), bit for bit.
    robot = station.robot
    assert np.array_equal(per_step["r"], np.array([robot.task_pose(q) for q in per_step["q"]]).reshape(
        per_step["r"].shape))
    # r̃ and Aᵀq̇, computed column-wise, are the Robot API's row by row (to rounding: numpy's and
    # the compiled kernels' sin/cos may differ in the last bit).
    for key, row_by_row in (("task_error", [robot.task_error(rd, r) for rd, r in zip(per_step["r_des"], per_step["r"])]),
                            ("constraint_residual", [robot.constraint_residual(q, v)
                                                     for q, v in zip(per_step["q"], per_step["v"])])):
        np.testing.assert_allclose(per_step[key], np.array(row_by_row).reshape(per_step[key].shape), rtol=1e-12,
                                   atol=1e-12 * max(1.0, float(np.max(np.abs(per_step["v"]), initial=0.0))), err_msg=key)
    # Every summary number (the peak error from the evaluation's B η: the same to rounding).
    numbers, eager_numbers = dict(facts.numbers), dict(eager_facts.numbers)
    peak, eager_peak = numbers.pop("peak_task_error_norm"), eager_numbers.pop("peak_task_error_norm")
    assert numbers == eager_numbers
    assert peak == pytest.approx(eager_peak, rel=1e-12, abs=1e-15)
    row_by_row = peak_error_norm(robot, per_step, reference_rate=lambda t: station.reference.evaluate(t)[1])
    assert peak == pytest.approx(row_by_row, rel=1e-12, abs=1e-15)


def test_a_first_same_as_last_scheme_reads_the_ports_from_the_cache_of_its_last_stage():
    """bogacki_shampine3's monitor reads the ports at every step (eager) and the model is evaluated
    no more often than the integrator evaluates the derivatives: the reads hit Drake's cache."""
    from drake_mm.systems import model_at_state
    station = build_closed_loop(load_scenario("paper_5dof", "{duration: 2.0, formulation: reduced, "
                                              "simulator_config: {integration_scheme: bogacki_shampine3}}"))
    calls = []
    calc = model_at_state._ModelFromState.calc
    try:
        model_at_state._ModelFromState.calc = lambda self, c, v: calls.append(1) or calc(self, c, v)
        simulator, monitor = prepare_simulator(station)
        outcome, wall = advance(simulator, station.scenario.duration)
    finally:
        model_at_state._ModelFromState.calc = calc
    assert outcome.status == "ok"
    evaluations = simulator.get_integrator().get_num_derivative_evaluations()
    assert len(monitor.recorder) == simulator.get_num_steps_taken() + 1   # and Initialize's
    assert len(calls) <= evaluations
    facts, per_step, _ = gather(station, simulator, monitor, RunOutcome(), wall)
    assert facts.numbers["last_task_error_norm"] < 1e-2 and len(per_step["t"]) == len(monitor.recorder)


def test_drift_distance_is_the_trapezoid_of_the_residual_norm():
    t = np.array([0.0, 0.5, 1.5])
    residual = np.array([[0.0, 0.0], [3.0, 4.0], [0.0, 1.0]])   # norms 0, 5, 1
    assert drift_distance(t, residual) == pytest.approx(0.5 * 2.5 + 1.0 * 3.0)
    assert drift_distance(t, np.zeros((3, 0))) == 0.0 and drift_distance(t[:1], residual[:1]) == 0.0


def test_the_summary_reports_the_drift_distance_of_the_projection():
    from drake_mm.sim.run import run_scenario
    s = run_scenario(load_scenario("paper_5dof", "{duration: 2.0, simulator_config: {accuracy: 1e-4}}")).summary
    # Loose accuracy: every step drifts, and ∫|Aᵀq̇|dt is bounded by the peak residual times the time.
    assert 0 < s["constraint_drift_distance"] <= s["max_constraint_residual"] * 2.0


@pytest.mark.parametrize("scheme", ["runge_kutta3", "bogacki_shampine3"])   # recorded after the run, read eagerly
def test_a_non_finite_state_fails_the_run_before_any_evaluation_and_is_not_recorded(scheme):
    from pydrake.systems.framework import EventStatus
    station = build_closed_loop(load_scenario("paper_5dof", f"{{formulation: reduced, duration: 0.1, "
                                              f"simulator_config: {{integration_scheme: {scheme}}}}}"))
    simulator, monitor = prepare_simulator(station)
    simulator.Initialize()
    context = simulator.get_mutable_context()
    rows = len(monitor.recorder)
    x = context.get_continuous_state_vector().CopyToVector()
    x[0] = np.nan
    context.SetContinuousState(x)
    status = monitor(context)
    assert status.severity() == EventStatus.Severity.kFailed and "non-finite" in status.message()
    assert len(monitor.recorder) == rows
