"""What a run's log says about its limits (reported in summary.json), whatever its controller.

drake_mm's controllers clip torques exactly (the QP bounds them to its solver's tolerance);
velocity limits are held by a damper in the controller (controllers.ResolvedAccelerationController),
which steers η onto its limit exponentially but cannot win against tight torque limits. A
controller of the user's own (on the station's ports) may do neither. So the log is the judge:
η within VELOCITY_LIMITED_FRACTION of a limit counts as limited (in saturation_time_s), η beyond
it by more than VELOCITY_LIMIT_TOLERANCE (the damper's overshoot over one step), τ beyond its limit
by more than TORQUE_LIMIT_TOLERANCE or q beyond its position limit by more than
POSITION_LIMIT_TOLERANCE is a violation that the run reports. The max_*_limit_violation fields
are the largest excess in the limit's own units, 0 when held.
"""

import math

import numpy as np

VELOCITY_LIMITED_FRACTION = 0.99
VELOCITY_LIMIT_TOLERANCE = 0.01
# m or rad beyond a joint's position limit that a run reports as a violation: above what a sampled QP
# lets a joint cross between its samples (1.9e-6 rad for the paper robot's θ4 at 500 Hz, measured).
POSITION_LIMIT_TOLERANCE = 1e-5
# Fraction of a torque limit that τ may exceed it by: a QP solver's tolerance (the QP at 500 Hz crosses the
# paper robot's heading torque bound by 3e-9 of it, measured); drake_mm's clipping, not at all.
TORQUE_LIMIT_TOLERANCE = 1e-6
# Of base.wheel_torque_limit: the QP holds wheel torques to its solver's tolerance, and they are held
# constant between samples.
WHEEL_TORQUE_TOLERANCE = 1e-6


def max_limit_violation(x, limits) -> float | None:
    """max over samples and entries of max(|x_i| − limit_i, 0), in the limit's units; 0 without limits,
    None where a limited entry became infinite (JSON has no inf; the run failed)."""
    if limits is None or len(x) == 0:
        return 0.0
    with np.errstate(invalid="ignore"):   # inf − inf where an unlimited entry ran away: not beyond a limit
        over = np.abs(np.asarray(x, float)) - np.asarray(limits, float)
    worst = float(max(np.max(np.where(np.isnan(over), 0.0, over)), 0.0))
    return worst if math.isfinite(worst) else None


def torque_limit_report(tau, torque_limits, names) -> tuple[dict, str]:
    """How far τ went beyond its torque limits (N or N·m, 0 when held), and why, if beyond the tolerance.

    Returns:
        ({"max_torque_limit_violation": ...}, "" or a sentence naming the actuator).
    """
    worst = max_limit_violation(tau, torque_limits)
    if worst == 0.0 or worst is None:   # held, or τ not finite: the run failed and says so
        return {"max_torque_limit_violation": worst}, ""
    limits = np.asarray(torque_limits, float)
    with np.errstate(invalid="ignore"):
        relative = (np.abs(tau) - limits) / limits
    relative = np.where(np.isnan(relative), 0.0, relative)
    i = int(np.unravel_index(np.argmax(relative), relative.shape)[1])
    if relative[:, i].max() <= TORQUE_LIMIT_TOLERANCE:
        return {"max_torque_limit_violation": worst}, ""
    return {"max_torque_limit_violation": worst}, (
        f"tau[{i}] ({names[i]}) reached {float(np.abs(tau[:, i]).max()):.4g}, beyond its torque limit {limits[i]:g} "
        "(the actuation the station was given: a controller that neither clips nor bounds it?)")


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
                "velocity_limit_exceeded_fraction": 0.0, "max_velocity_limit_violation": 0.0}, None
    with np.errstate(all="ignore"):
        ratio = np.abs(eta) / np.asarray(velocity_limits)
    ratio = np.where(np.isfinite(ratio), ratio, np.inf)
    over = np.any(ratio > 1 + VELOCITY_LIMIT_TOLERANCE, axis=1)
    dt = np.diff(t) if len(t) > 1 else np.zeros(0)
    return {"peak_velocity_limit_ratio": (float(np.max(ratio)) if math.isfinite(np.max(ratio)) else None),
            "velocity_limit_exceeded_time_s": float(np.sum(dt[over[:-1]])),
            "velocity_limit_exceeded_fraction": float(np.mean(over)),
            "max_velocity_limit_violation": max_limit_violation(eta, velocity_limits)}, \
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


def wheel_limit_report(description, log: dict) -> tuple[dict, str]:
    """How far the drive wheels went beyond the base's wheel_speed_limit (rad/s) and wheel_torque_limit
    (N·m) (0 when held or not given), and why, beyond VELOCITY_LIMIT_TOLERANCE of the speed limit (η's
    rule) or WHEEL_TORQUE_TOLERANCE of the torque limit (held exactly between samples)."""
    base = description.base
    if "wheel_speeds" in log:
        columns = {"speed": log["wheel_speeds"], "torque": log["wheel_torques"]}
    elif base.kind == "differential_drive_wheels":   # η and τ begin with the wheels' own
        columns = {"speed": log["eta"][:, :2], "torque": log["tau"][:, :2]}
    else:
        columns = {}
    out, breaches = {}, []
    for what, limit, unit, tolerance in (("speed", base.wheel_speed_limit, "rad/s", VELOCITY_LIMIT_TOLERANCE),
                                         ("torque", base.wheel_torque_limit, "N·m", WHEEL_TORQUE_TOLERANCE)):
        values = columns.get(what)
        if limit is None or values is None or len(values) == 0:
            out[f"max_wheel_{what}_limit_violation"] = 0.0
            continue
        over = np.abs(values) - limit
        worst = float(max(np.max(over), 0.0))
        out[f"max_wheel_{what}_limit_violation"] = worst if math.isfinite(worst) else None   # JSON has no NaN
        if not worst <= tolerance * limit:   # NaN too
            side = ("left", "right")[int(np.unravel_index(np.nanargmax(over), over.shape)[1])]
            breaches.append(f"the {side} wheel's {what} went {worst:.3g} {unit} beyond base.wheel_{what}_limit "
                            f"{limit:g} {unit}")
    return out, "; ".join(breaches)
