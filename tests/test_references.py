"""Task-space references: values and derivatives against their formulas."""

import numpy as np
import pytest

from drake_mm import references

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
