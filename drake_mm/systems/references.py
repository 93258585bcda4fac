"""Task-space references r_d(t) as Drake trajectories (Section 5).

The paper's reference is a linear interpolation between two points in task
space, which need not respect the wheel constraint. Also provided: a smooth
rest-to-rest quintic segment and a list of waypoints. Each is a
PiecewisePolynomial; `TaskReferenceSource` turns it into the (r_d, ṙ_d, r̈_d)
input of the RAC law, holding the end points outside the trajectory's span.
"""

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState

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


class TaskReferenceSource(LeafSystemWithoutContinuousState):
    """Outputs `task_reference` = (r_d, ṙ_d, r̈_d) of a trajectory, holding its end points.

    ṙ_d jumps at the corners of a line (r̈_d at quintic joins). An
    error-controlled integrator stepping across such a jump, or ending a step
    on it, shrinks its step until it gives up. So the active segment is
    discrete state, switched by an update event at each break: a step never
    straddles a break, and every stage of a step sees the same polynomial
    (the one of the segment the step lies in), as in a hybrid system.
    """

    def __init__(self, trajectory):
        super().__init__()
        self._rows = trajectory.rows()
        self._breaks = list(trajectory.get_segment_times())
        count = trajectory.get_number_of_segments()
        # Per segment, one matrix K with (r_d, ṙ_d, r̈_d) = K · (1, τ, τ², ...) in local time τ:
        # a single matrix-vector product per evaluation instead of three trajectory calls.
        self._segments = [self._segment_matrix(trajectory, k) for k in range(count)]
        self._degree = self._segments[0].shape[1] - 1 if count else 0
        self._exponents = np.arange(self._degree + 1)
        self._hold = (trajectory.value(trajectory.start_time())[:, 0], trajectory.value(trajectory.end_time())[:, 0])
        # Segment index -1 holds the start (before start_time), `count` holds the goal.
        self._segment = self.DeclareDiscreteState([self.segment_at(0.0)])
        self.DeclareVectorOutputPort("task_reference", 3 * self._rows, self._calc,
                                     {self.time_ticket(), self.xd_ticket()})
        # The default state is right for a run from t = 0 only: a run may start at any
        # simulator_config.start_time, past breaks whose events (below) then never fire.
        self.DeclareInitializationDiscreteUpdateEvent(self._switch)
        for t in self._breaks:
            if t >= 0.0:   # one event per break (Drake has no one-shot timed event; the period outlasts any run)
                self.DeclarePeriodicDiscreteUpdateEvent(period_sec=1e12, offset_sec=float(t), update=self._switch)

    @staticmethod
    def _segment_matrix(trajectory, k):
        rows = trajectory.rows()
        coefficients = [np.asarray(trajectory.getPolynomial(k, i, 0).GetCoefficients(), float) for i in range(rows)]
        degree = max(2, max(len(c) for c in coefficients) - 1)
        C = np.zeros((rows, degree + 1))
        for i, c in enumerate(coefficients):
            C[i, :len(c)] = c
        powers = np.arange(degree + 1, dtype=float)
        C1 = np.zeros_like(C)
        C1[:, :-1] = C[:, 1:] * powers[1:]        # d/dτ Σ c_j τ^j = Σ j c_j τ^(j−1)
        C2 = np.zeros_like(C)
        C2[:, :-1] = C1[:, 1:] * powers[1:]
        return np.vstack([C, C1, C2])

    def segment_at(self, t: float) -> int:
        """The segment a step starting at t lies in (right-continuous)."""
        if t < self._breaks[0]:
            return -1
        return min(sum(1 for b in self._breaks[1:] if b <= t), len(self._segments))

    def _switch(self, context, discrete_state):
        discrete_state.set_value(self._segment, [self.segment_at(context.get_time())])

    def evaluate(self, t: float, segment: int | None = None):
        """(r_d, ṙ_d, r̈_d) at time t, on `segment` (default: the one t lies in)."""
        out = self._stacked(t, self.segment_at(t) if segment is None else segment)
        rows = self._rows
        return out[:rows], out[rows:2 * rows], out[2 * rows:]

    def _stacked(self, t: float, k: int):
        if k < 0 or k >= len(self._segments):
            return np.concatenate([self._hold[0 if k < 0 else 1], np.zeros(2 * self._rows)])
        # Segments are evaluated on their own polynomial, also at their end time (see class doc).
        return self._segments[k] @ ((t - self._breaks[k]) ** self._exponents)

    def _calc(self, context, output):
        k = int(context.get_discrete_state(self._segment).get_value()[0])
        output.SetFromVector(self._stacked(context.get_time(), k))
