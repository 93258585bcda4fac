"""The numbers of a run (summary.json's content), from its per-step log, how it ended and what
could be written.

Computed from the per-step log only, so that no output option (a replay, a live viewer,
log_period) changes them. `summarize` is the one author of a summary: it decides the status
(the run's outcome, a velocity-limit breach, a file that could not be written) and every field.
"""

import dataclasses
import math

import numpy as np

from drake_mm.sim.actuator_limits import (position_limit_report, saturation_time, torque_limit_report,
                                          velocity_limit_report, wheel_limit_report)
from drake_mm.sim.log import drift_distance, peak_error_norm, slip_summary
from drake_mm.sim.results import SUMMARY
from drake_mm.systems.qp_controller import TICK_NAMES
from drake_mm.station.closed_loop import ClosedLoop, find_qp


def finite_or_none(x):
    return float(x) if math.isfinite(x) else None   # JSON has no NaN


@dataclasses.dataclass(frozen=True)
class Written:
    """What a run's writer managed: the files written, in order, and "name: why" for each file
    that could not be (summary.json, written last, is not among either)."""
    files: tuple[str, ...] = ()
    errors: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class RunFacts:
    """How a run ended and what its per-step log measured: all that its summary is decided from.

    Built once after the run (`measure`); `summarize` turns it into the summary, before the files
    are written (for the plots' titles) and after (with what could be written).
    """
    station: ClosedLoop
    status: str                 # sim/outcome.RunOutcome.status
    reason: str
    exception: str | None       # the type name of what ended the run, if it raised
    sim_time: float
    wall: float
    numbers: dict | None = None          # the log's numbers (`measure`); None: the log could not be gathered
    last_task_error: tuple = ()          # r̃ at the last step
    velocity_breach: str = ""            # why η broke its velocity limits; "" if it did not
    position_breach: str = ""            # why q went beyond its position limits; "" if it did not
    wheel_breach: str = ""               # why the drive wheels went beyond their envelope; "" if they did not
    torque_breach: str = ""              # why τ went beyond its torque limits; "" if it did not


def _reference_rate(station: ClosedLoop):
    """ṙ_d(t) (right-continuous) of a TaskReferenceSource, else None (e.g. teleop's filter)."""
    source = station.reference
    return (lambda t: source.evaluate(t)[1]) if hasattr(source, "evaluate") else None


def measure(station: ClosedLoop, log: dict, status: str, reason: str, sim_time: float, wall: float,
            integrator, log_samples: int | None = None, steps: int | None = None,
            exception: str | None = None, task_rate: np.ndarray | None = None) -> RunFacts:
    """The run's facts, from the per-step `log` (so no output option changes them).

    Args:
        status, reason, exception: how the run ended (sim/outcome.RunOutcome).
        log_samples: rows of the saved (maybe resampled) log; default the per-step log's.
        steps: the step count when the integrator did not take the steps (a discrete plant).
        task_rate: ṙ = B η at the steps, if the log's evaluation gave it (sim/log.StepRecorder).
    """
    robot = station.robot
    error = log["task_error"]
    have = len(error) > 0
    last = error[-1] if have else np.full(robot.plant_model.task_size, math.nan)
    actuators = robot.description.actuators
    velocity, i = velocity_limit_report(log["t"], log["eta"], actuators.velocity_limits)
    breach = "" if velocity["velocity_limit_exceeded_time_s"] <= 0 else (
        f"eta[{i}] reached {velocity['peak_velocity_limit_ratio']:.3g} x its velocity limit "
        f"{actuators.velocity_limits[i]:g} and was beyond it in "
        f"{100 * velocity['velocity_limit_exceeded_fraction']:.0f} % of the samples ("
        + ("the QP's velocity bound did not hold between its samples; raise the rate"
           if station.scenario.controller.kind == "qp" else
           "the velocity damper cannot hold it with these torque limits; raise torque_limits or lower the gains")
        + ")")
    lower, upper = robot.description.position_limits()
    position, position_breach = position_limit_report(log["q"], lower, upper, robot.position_names)
    wheels, wheel_breach = wheel_limit_report(robot.description, log)
    if wheel_breach:
        wheel_breach += ("" if station.scenario.controller.kind == "qp" else
                         " (controller kind rac does not know it; controller {kind: qp} holds it)")
    ticks = qp_ticks(station, integrator.get_context())   # the simulator's context: where the QP counted
    if position_breach:
        position_breach += (" (controller kind rac does not know them; controller {kind: qp} holds them)"
                            if station.scenario.controller.kind != "qp" else
                            " (the QP's solvers failed, see controller_failure)" if ticks["controller_failure"]
                            else " (between the QP's samples; raise controller.rate)")
    torque, torque_breach = torque_limit_report(log["tau"], actuators.torque_limits, robot.velocity_names)
    numbers = {
        "last_task_error_norm": finite_or_none(np.linalg.norm(last)),
        # Between the steps too (sim/log.peak_error_norm): a peak inside a long step is not missed.
        "peak_task_error_norm": finite_or_none(peak_error_norm(
            robot, log, reference_rate=_reference_rate(station), task_rate=task_rate,
            reference_breaks=None if station.trajectory is None else station.trajectory.get_segment_times()))
        if have else None,
        # |Aᵀq̇| at every step end, as the integrator left it (the monitor only observes; the drift
        # correction acts in the diagram, within the next step). k = 0 (omnidirectional): 0.
        "max_constraint_residual": finite_or_none(np.max(np.abs(log["constraint_residual"]), initial=0.0))
        if have else None,
        # ∫ |Aᵀq̇| dt (m for a differential drive: how far the wheels slid sideways), by the
        # trapezoid over the step ends: the drift's cost over the run, not one step's.
        "constraint_drift_distance": drift_distance(log["t"], log["constraint_residual"]) if have else None,
        "saturation_time_s": saturation_time(log["t"], log["tau"], actuators.torque_limits, log["eta"],
                                             actuators.velocity_limits),
        "torque_saturation_time_s": saturation_time(log["t"], log["tau"], actuators.torque_limits),
        **velocity,
        **position,
        **wheels,
        **torque,
        # A discrete plant (formulation contact) takes fixed steps without the integrator.
        "steps": int(integrator.get_num_steps_taken()) if steps is None else int(steps),
        "derivative_evaluations": int(integrator.get_num_derivative_evaluations()),
        "log_samples": int(len(log["t"]) if log_samples is None else log_samples),
        # Formulation contact: the wheels' slip measured on the contact plant (else None: ideal rolling).
        **slip_summary(log),
        **ticks,
    }
    return RunFacts(station, status, reason, exception, sim_time, wall, numbers, tuple(last), breach,
                    position_breach, wheel_breach, torque_breach)


def qp_ticks(station: ClosedLoop, root_context) -> dict:
    """The QP's ticks: how many, how many needed the slack program because the bounds could not all hold
    (`qp_infeasible_ticks`), and `controller_failure`, one line if a solver failed (None otherwise;
    all None for a controller without a sampled QP)."""
    qp = find_qp(station.controller)
    counts = None if qp is None else qp.tick_counts(qp.GetMyContextFromRoot(root_context))
    if counts is None:
        return {"qp_ticks": None, "qp_infeasible_ticks": None, "controller_failure": None}
    ticks = sum(counts[name] for name in TICK_NAMES)
    result = counts["first_failure_result"]
    why = (" (the bounds alone cannot all hold, e.g. torque limits too small to stop a joint before its position "
           "limit)") if result == "kInfeasibleConstraints" else ""
    failure = None if not counts["failed"] else (
        f"the QP's solvers failed at {counts['failed']} of {ticks} ticks (first at t = "
        f"{counts['first_failure_time_s']:.6g} s: {result}{why}); those ticks applied the unconstrained τ "
        "clipped to the torque limits")
    return {"qp_ticks": ticks, "qp_infeasible_ticks": counts["infeasible"], "controller_failure": failure}


def sensing(controller) -> dict:
    """What the controller saw: the rate is said beside it; the noise (σ of q and η, the seed) and the delay."""
    noise = controller.noise
    rate = controller.sample_rate()
    return {"sensor_noise": None if noise is None else {"q": noise.q, "eta": noise.eta, "seed": noise.seed},
            "sensor_delay_periods": int(controller.delay_periods),
            "sensor_delay_s": float(controller.delay_periods / rate) if rate else 0.0}


def summarize(facts: RunFacts, written: Written | None = None) -> dict:
    """The run's summary: its status and every field, decided here only.

    The status is the run's outcome, except that a run that ended "ok" is "limit_exceeded" when η
    broke its velocity limits by more than actuator_limits.VELOCITY_LIMIT_TOLERANCE, q its position
    limits by more than actuator_limits.POSITION_LIMIT_TOLERANCE or τ its torque limits by more than
    actuator_limits.TORQUE_LIMIT_TOLERANCE, and "failed"
    when a file could not be written (`written.errors`, also in the reason). A run that did not
    finish ("failed", "error", "interrupted") has no final error (None; its last one is
    `last_task_error_norm`); a file that could not be written does not unfinish it.

    Args:
        written: what the writer wrote (sim/run.py); None when nothing is written (no `files`,
            `output_errors`).
    """
    station, status, reason = facts.station, facts.status, facts.reason
    scenario, robot = station.scenario, station.robot
    breaches = [b for b in (facts.position_breach, facts.velocity_breach, facts.wheel_breach, facts.torque_breach)
                if b]
    if status == "ok" and breaches:
        status, reason = "limit_exceeded", "; ".join(breaches)
    finished = facts.numbers is not None and status in ("ok", "limit_exceeded")
    if written is not None and written.errors:
        note = f"results could not be written ({'; '.join(written.errors)})"
        reason = f"{reason}; {note}" if reason else note
        if status == "ok":
            status = "failed"
    summary = {"status": status, "reason": reason, "exception": facts.exception,
               "failure_time_s": None if finished else finite_or_none(facts.sim_time),
               "robot": robot.name, "formulation": scenario.formulation,
               # The controller of the scenario (a user's own controller: what the scenario would have run).
               "controller": scenario.controller.kind, "control_rate_hz": scenario.controller.sample_rate(),
               **sensing(scenario.controller)}
    if facts.numbers is None:   # a bug while gathering the log: what is known
        summary.update({"final_task_error": None, "final_task_error_norm": None})
    else:
        final = np.asarray(facts.last_task_error if finished else np.full(len(facts.last_task_error), math.nan))
        summary.update({
            "integration_scheme": scenario.simulator_config.integration_scheme,
            "accuracy": scenario.simulator_config.accuracy,
            "task_names": robot.task_names,
            "task_error_names": robot.task_error_names,   # final_task_error's rows
            "final_task_error": [finite_or_none(x) for x in final] if finished else None,
            "final_task_error_norm": finite_or_none(np.linalg.norm(final)),
            **facts.numbers,
        })
    summary.update({"sim_time_s": float(facts.sim_time), "wall_time_s": facts.wall,
                    "realtime_factor": float(facts.sim_time / facts.wall) if facts.wall > 0 else None,
                    **station.mismatch})   # model_mismatch (bool), model_mismatch_fields
    if written is not None:
        summary.update({"files": [*written.files, SUMMARY], "output_errors": list(written.errors)})
    return summary
