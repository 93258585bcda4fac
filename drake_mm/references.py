"""Task-space references r_d(t) as Drake trajectories (Section 5).

The paper's reference is a linear interpolation between two points in task
space, which need not respect the wheel constraint. Also provided: a smooth
rest-to-rest quintic segment and a list of waypoints. Each is a
PiecewisePolynomial; `TrajectorySource(traj, output_derivative_order=2)`
turns it into the (r_d, ṙ_d, r̈_d) input of the RAC law, with zero
derivatives outside the trajectory's time span (holding the end points).
"""

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

# s(τ) = 10τ³ − 15τ⁴ + 6τ⁵: zero velocity and acceleration at both ends.
_QUINTIC = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])


def line(start, goal, duration: float, start_time: float = 0.0) -> PiecewisePolynomial:
    """Constant-velocity straight line from `start` to `goal` in `duration` seconds."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    return PiecewisePolynomial.FirstOrderHold([start_time, start_time + duration],
                                              np.column_stack([start, goal]))


def _quintic_segment(start, goal, duration):
    delta = goal - start
    # Coefficients in local time t = τ T: c_k = s_k Δ / T^k.
    scale = np.array([duration ** -k for k in range(6)])
    return np.array([[Polynomial(list(_QUINTIC * scale * d + np.eye(6)[0] * s0))]
                     for s0, d in zip(start, delta)])


def quintic(start, goal, duration: float, start_time: float = 0.0) -> PiecewisePolynomial:
    """Rest-to-rest quintic from `start` to `goal`: continuous ṙ_d and r̈_d."""
    return waypoints([start, goal], [duration], "quintic", start_time)


def waypoints(points, durations, interpolation: str = "line", start_time: float = 0.0) -> PiecewisePolynomial:
    """Through `points` (first = start), segment i taking `durations[i]` seconds.

    Args:
        interpolation: "line" (the paper's linear interpolation, piecewise) or
            "quintic" (rest-to-rest at every waypoint).
    """
    points = [np.asarray(p, float) for p in points]
    if len(durations) != len(points) - 1:
        raise ValueError(f"durations: expected {len(points) - 1} values, one per segment, got {len(durations)}")
    breaks = start_time + np.concatenate([[0.0], np.cumsum(durations)])
    if interpolation == "line":
        return PiecewisePolynomial.FirstOrderHold(breaks, np.column_stack(points))
    if interpolation == "quintic":
        segments = [_quintic_segment(points[i], points[i + 1], durations[i]) for i in range(len(durations))]
        return PiecewisePolynomial(segments, list(breaks))
    raise ValueError(f"interpolation: expected 'line' or 'quintic', got {interpolation!r}")
