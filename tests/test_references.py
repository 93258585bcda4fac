"""Task-space references: values and derivatives against their formulas."""

import numpy as np
import pytest

from drake_mm.systems import references

START, GOAL = np.array([0.2, -0.1, 0.5]), np.array([1.2, 0.4, -0.3])


def _source_output(traj, t):
    source = references.TaskReferenceSource(traj)
    return np.array(source.evaluate(t))


def test_line_is_the_papers_linear_interpolation():
    traj = references.line(START, GOAL, 4.0, start_time=1.0)
    for t in (1.0, 2.0, 3.5, 5.0):
        np.testing.assert_allclose(traj.value(t)[:, 0], START + (t - 1.0) / 4.0 * (GOAL - START), atol=1e-15)
    r, rdot, rddot = _source_output(traj, 2.5)
    np.testing.assert_allclose(rdot, (GOAL - START) / 4.0, atol=1e-15)
    np.testing.assert_allclose(rddot, 0.0, atol=1e-15)
    # Before and after: hold the end points, at rest.
    # Right-continuous: at the end time ṙ_d has already jumped to zero.
    for t, point in ((0.5, START), (5.0, GOAL), (7.0, GOAL)):
        r, rdot, rddot = _source_output(traj, t)
        np.testing.assert_allclose(r, point, atol=1e-15)
        np.testing.assert_allclose(rdot, 0.0)


def test_quintic_is_rest_to_rest_and_smooth():
    T = 2.0
    traj = references.quintic(START, GOAL, T)
    for t in (0.0, T):
        np.testing.assert_allclose(traj.derivative(1).value(t)[:, 0], 0.0, atol=1e-13)
        np.testing.assert_allclose(traj.derivative(2).value(t)[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.value(T)[:, 0], GOAL, atol=1e-14)
    tau = 0.3
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    np.testing.assert_allclose(traj.value(tau * T)[:, 0], START + s * (GOAL - START), atol=1e-14)
    sdot = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    np.testing.assert_allclose(traj.derivative(1).value(tau * T)[:, 0], sdot * (GOAL - START), atol=1e-13)


def test_quintic_reference_rates_are_the_derivatives_of_r_d():
    """The `task_reference` port's ṙ_d and r̈_d are the time derivatives of its r_d (central
    differences inside each segment of a two-segment quintic), and r_d is the trajectory's."""
    traj = references.waypoints([START, GOAL, np.array([0.0, 0.3, 0.1])], [2.0, 1.5], "quintic", start_time=0.5)
    source = references.TaskReferenceSource(traj)
    context = source.CreateDefaultContext()

    def port(t):
        context.SetTime(t)
        context.SetDiscreteState([source.segment_at(t)])
        return source.get_output_port().Eval(context).reshape(3, 3)   # rows r_d, ṙ_d, r̈_d

    h = 1e-5
    for t in (0.6, 1.1, 1.9, 2.7, 3.3, 3.9):
        r, rdot, rddot = port(t)
        np.testing.assert_allclose(r, traj.value(t)[:, 0], atol=1e-14)
        below, above = port(t - h), port(t + h)
        np.testing.assert_allclose(rdot, (above[0] - below[0]) / (2 * h), atol=1e-8, err_msg=f"ṙ_d at {t}")
        np.testing.assert_allclose(rddot, (above[1] - below[1]) / (2 * h), atol=1e-8, err_msg=f"r̈_d at {t}")
        assert np.linalg.norm(rddot) > 0.1   # a point where r̈_d is not trivially zero


@pytest.mark.parametrize("interpolation", ["line", "quintic"])
def test_waypoints_pass_through_every_point(interpolation):
    points = [START, GOAL, np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0])]
    durations = [1.0, 2.0, 0.5]
    traj = references.waypoints(points, durations, interpolation, start_time=0.25)
    times = 0.25 + np.concatenate([[0], np.cumsum(durations)])
    for t, point in zip(times, points):
        np.testing.assert_allclose(traj.value(t)[:, 0], point, atol=1e-14)


def test_waypoints_need_one_duration_per_segment():
    with pytest.raises(ValueError, match="durations: expected 2 values"):
        references.waypoints([START, GOAL, START], [1.0])


@pytest.mark.parametrize("start_time", [0.5, 1.0, 2.0, 3.5])
def test_a_run_starting_late_outputs_the_segment_it_starts_in(start_time):
    """simulator_config.start_time past some breaks: the output is the trajectory's value
    from the first evaluation on, and stays so across the next break."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput
    traj = references.waypoints([START, GOAL, START + 1.0, GOAL - 1.0], [1.0, 2.0, 1.0])   # breaks 0, 1, 3, 4
    builder = DiagramBuilder()
    source = builder.AddSystem(references.TaskReferenceSource(traj))
    logger = LogVectorOutput(source.get_output_port(), builder, 0.125)
    simulator = Simulator(builder.Build())
    simulator.get_mutable_context().SetTime(start_time)
    simulator.Initialize()
    simulator.AdvanceTo(4.5)
    log = logger.FindLog(simulator.get_context())
    for t, value in zip(log.sample_times(), log.data().T):
        assert np.allclose(value[:3], traj.value(t)[:, 0], atol=1e-12), t
        # ṙ_d jumps at the breaks (a sample there may see either side); between them it is the segment's.
        if t < traj.end_time() and min(abs(t - b) for b in traj.get_segment_times()) > 1e-9:
            assert np.allclose(value[3:6], traj.derivative(1).value(t)[:, 0], atol=1e-9), t


def test_a_scenario_starting_late_tracks_the_segment_it_starts_in():
    from drake_mm.scenario.loading import load_scenario
    from drake_mm.sim.run import run_scenario
    text = ("{simulator_config: {start_time: 2.0}, duration: 2.5, reference: {kind: waypoints, "
            "points: [[0.6, 0.2, 0.3], [1.0, 0.6, 0.6]], durations: [1.0, 2.0]}}")
    result = run_scenario(load_scenario("paper_5dof", text))
    station_log = result.log
    assert station_log["t"][0] == 2.0 and result.summary["status"] == "ok"
    # At t = 2 the reference is 1/2 of the way along the second segment (1 s into 2 s).
    assert np.allclose(station_log["r_des"][0], [0.8, 0.4, 0.45], atol=1e-12)
