"""The numbers of a run (summary.json's content), from its per-step log and how it ended.

Computed from the per-step log only, so that no output option (a replay, a live viewer,
log_period) changes them.
"""

import math

import numpy as np

from drake_mm.sim.actuator_limits import saturation_time, velocity_limit_report
from drake_mm.sim.log import peak_error_norm, slip_summary
from drake_mm.station.closed_loop import ClosedLoop


def finite_or_none(x):
    return float(x) if math.isfinite(x) else None   # JSON has no NaN


def _reference_rate(station: ClosedLoop):
    """ṙ_d(t) (right-continuous) of a TaskReferenceSource, else None (e.g. teleop's filter)."""
    source = station.reference
    return (lambda t: source.evaluate(t)[1]) if hasattr(source, "evaluate") else None


def summarize(station: ClosedLoop, log: dict, status: str, reason: str, sim_time: float, wall: float,
              integrator, monitor=None, log_samples: int | None = None, steps: int | None = None,
              exception: str | None = None) -> dict:
    """The run's numbers, from the per-step `log` (so no output option changes them).

    A run that did not finish ("failed", "error", "interrupted") has no final error (None; its
    last one is `last_task_error_norm`), and a run whose η broke its velocity limits by more than
    actuator_limits.VELOCITY_LIMIT_TOLERANCE has status "limit_exceeded".

    Args:
        monitor: the run's simulate.RunMonitor (its step-end residuals and projections), if any.
        exception: the type name of the exception that ended the run (run_outcome.RunOutcome).
    """
    scenario, robot = station.scenario, station.robot
    error = log["task_error"]
    have = len(error) > 0
    last = error[-1] if have else np.full(robot.terms.task_size, math.nan)
    actuators = robot.description.actuators
    velocity, i = velocity_limit_report(log["t"], log["eta"], actuators.velocity_limits)
    if status == "ok" and velocity["velocity_limit_exceeded_time_s"] > 0:
        status, reason = "limit_exceeded", (
            f"eta[{i}] reached {velocity['peak_velocity_limit_ratio']:.3g} x its velocity limit "
            f"{actuators.velocity_limits[i]:g} and was beyond it in "
            f"{100 * velocity['velocity_limit_exceeded_fraction']:.0f} % of the samples (the velocity damper "
            "cannot hold it with these torque limits; raise torque_limits or lower the gains)")
    finished = status in ("ok", "limit_exceeded")
    final = last if finished else np.full(len(last), math.nan)
    return {
        "status": status, "reason": reason, "exception": exception,
        "failure_time_s": finite_or_none(sim_time) if not finished else None,
        "robot": robot.name, "formulation": scenario.formulation,
        "integration_scheme": scenario.simulator_config.integration_scheme,
        "accuracy": scenario.simulator_config.accuracy,
        "task_names": robot.task_names,
        "task_error_names": robot.task_error_names,   # final_task_error's rows
        "final_task_error": [finite_or_none(x) for x in final] if finished else None,
        "final_task_error_norm": finite_or_none(np.linalg.norm(final)),
        "last_task_error_norm": finite_or_none(np.linalg.norm(last)),
        # Between the steps too (run_log.peak_error_norm): a peak inside a long step is not missed.
        "peak_task_error_norm": finite_or_none(peak_error_norm(robot, log, reference_rate=_reference_rate(station)))
        if have else None,
        # k = 0 (omnidirectional): no constraint, residual 0 by definition. At every step end, before
        # the projection formulation's velocity projection (the integrator's own drift).
        "max_constraint_residual": finite_or_none(max(np.max(np.abs(log["constraint_residual"]), initial=0.0),
                                                       0.0 if monitor is None else monitor.max_step_residual))
        if have else None,
        "velocity_projections": 0 if monitor is None else monitor.projections,
        "saturation_time_s": saturation_time(log["t"], log["tau"], actuators.torque_limits, log["eta"],
                                             actuators.velocity_limits),
        "torque_saturation_time_s": saturation_time(log["t"], log["tau"], actuators.torque_limits),
        **velocity,
        "sim_time_s": float(sim_time), "wall_time_s": wall,
        "realtime_factor": float(sim_time / wall) if wall > 0 else None,
        # A discrete plant (formulation contact) takes fixed steps without the integrator.
        "steps": int(integrator.get_num_steps_taken()) if steps is None else int(steps),
        "derivative_evaluations": int(integrator.get_num_derivative_evaluations()),
        "log_samples": int(len(log["t"]) if log_samples is None else log_samples),
        **station.mismatch,   # model_mismatch (bool), model_mismatch_fields
        # Formulation contact: the wheels' slip measured on the contact plant (else None: ideal rolling).
        **slip_summary(log),
    }


def failed_summary(station: ClosedLoop, status: str, reason: str, sim_time: float, wall: float,
                   exception: str | None) -> dict:
    """The summary when the log itself could not be gathered (a bug): what is known, and why."""
    return {"status": status, "reason": reason, "exception": exception,
            "failure_time_s": finite_or_none(sim_time), "robot": station.robot.name,
            "formulation": station.scenario.formulation, "final_task_error": None, "final_task_error_norm": None,
            "sim_time_s": float(sim_time), "wall_time_s": wall, **station.mismatch}
