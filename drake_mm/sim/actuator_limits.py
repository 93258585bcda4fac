"""What a run's log says about its actuator limits (reported in summary.json).

Torques are clipped exactly; velocity limits are held by a damper in the
controller (controllers.ResolvedAccelerationController), which steers η onto its
limit exponentially but cannot win against tight torque limits. So the log is
the judge: η within VELOCITY_LIMITED_FRACTION of a limit counts as limited (in
saturation_time_s), and η beyond it by more than VELOCITY_LIMIT_TOLERANCE (the
damper's overshoot over one step) is a violation that the run reports.
"""

import math

import numpy as np

VELOCITY_LIMITED_FRACTION = 0.99
VELOCITY_LIMIT_TOLERANCE = 0.01
# m or rad beyond a joint's position limit that a run reports as a violation: above what a sampled QP
# lets a joint cross between its samples (1.9e-6 rad for the paper robot's θ4 at 500 Hz, measured).
POSITION_LIMIT_TOLERANCE = 1e-5


def saturation_time(t, tau, limits, eta=None, velocity_limits=None) -> float:
    """Seconds during which any actuator was limited (left-sample rule): τ at its torque
    limit, or η at its velocity limit (see velocity_limited)."""
    if len(t) < 2 or (limits is None and velocity_limits is None):
        return 0.0
    limited = np.zeros(len(t) - 1, bool)
    if limits is not None:
        limited |= np.any(np.abs(tau[:-1]) >= np.asarray(limits) * (1 - 1e-9), axis=1)
    if velocity_limits is not None and eta is not None:
        limited |= velocity_limited(eta, velocity_limits)[:-1]
    return float(np.sum(np.diff(t)[limited]))


def velocity_limited(eta, velocity_limits) -> np.ndarray:
    """Per sample: is any |η_i| at (≥ 99 % of) its velocity limit."""
    return np.any(np.abs(eta) >= VELOCITY_LIMITED_FRACTION * np.asarray(velocity_limits), axis=1)


def velocity_limit_report(t, eta, velocity_limits) -> tuple[dict, int | None]:
    """How far and how long η went beyond its velocity limits.

    Returns:
        (summary fields, index of the actuator with the largest |η_i| / limit_i or None).
    """
    if velocity_limits is None or len(t) == 0:
        return {"peak_velocity_limit_ratio": None, "velocity_limit_exceeded_time_s": 0.0,
                "velocity_limit_exceeded_fraction": 0.0}, None
    with np.errstate(all="ignore"):
        ratio = np.abs(eta) / np.asarray(velocity_limits)
    ratio = np.where(np.isfinite(ratio), ratio, np.inf)
    over = np.any(ratio > 1 + VELOCITY_LIMIT_TOLERANCE, axis=1)
    dt = np.diff(t) if len(t) > 1 else np.zeros(0)
    return {"peak_velocity_limit_ratio": (float(np.max(ratio)) if math.isfinite(np.max(ratio)) else None),
            "velocity_limit_exceeded_time_s": float(np.sum(dt[over[:-1]])),
            "velocity_limit_exceeded_fraction": float(np.mean(over))}, \
        int(np.unravel_index(np.argmax(ratio), ratio.shape)[1])


def position_limit_report(q, lower, upper, names) -> tuple[dict, str]:
    """How far q went beyond its position limits (m or rad, 0 when held), and why, if beyond the tolerance.

    Returns:
        ({"max_position_limit_violation": ...}, "" or a sentence naming the coordinate).
    """
    if len(q) == 0 or not (np.isfinite(lower).any() or np.isfinite(upper).any()):
        return {"max_position_limit_violation": 0.0}, ""
    over = np.maximum(np.maximum(q - upper, lower - q), 0.0)
    i = int(np.unravel_index(np.argmax(over), over.shape)[1])
    worst = float(over[:, i].max())
    if worst <= POSITION_LIMIT_TOLERANCE:
        return {"max_position_limit_violation": worst}, ""
    return {"max_position_limit_violation": worst}, (
        f"{names[i]} went {worst:.3g} beyond its limits [{lower[i]:g}, {upper[i]:g}]")

