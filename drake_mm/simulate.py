"""Runs a scenario on Drake's Simulator and writes its results.

A run that fails (the integrator gives up, a value turns non-finite) or is
interrupted still writes everything it computed up to that time.
"""

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from drake_mm import results
from drake_mm.constraints import DifferentialDrive
from drake_mm.scenario import Scenario
from drake_mm.station import Station, build_station, set_initial_state


@dataclasses.dataclass
class RunResult:
    summary: dict
    log: dict
    out_dir: Path | None


def _collect_log(station: Station, context) -> dict:
    """Logged samples as arrays, plus r, the error and Aᵀq̇ computed from q (exactly)."""
    robot = station.robot
    n, m, p = robot.num_positions, robot.num_actuators, robot.terms.task_size
    logs = {k: lg.FindLog(context) for k, lg in station.loggers.items()}
    t = logs["estimated_state"].sample_times()
    plant_state = logs["plant_state"].data().T
    est = logs["estimated_state"].data().T
    tau = logs["tau"].data().T
    ref = logs["reference"].data().T
    size = min(len(t), len(plant_state), len(est), len(tau), len(ref))
    t = t[:size]
    q, v = plant_state[:size, :n], plant_state[:size, n:]
    r = np.array([robot.task_pose(qi) for qi in q]).reshape(size, p)
    r_des = ref[:size, :p]
    error = np.array([robot.task_error(rd, ri) for rd, ri in zip(r_des, r)]).reshape(size, p)
    residual = np.array([robot.constraint_residual(qi, vi) for qi, vi in zip(q, v)]).reshape(size, robot.num_constraints)
    log = {"t": t, "q": q, "v": v, "eta": est[:size, n:].reshape(size, m), "r": r, "r_des": r_des,
           "task_error": error, "tau": tau[:size].reshape(size, m), "constraint_residual": residual}
    base = robot.description.base
    if base.kind == "differential_drive" and base.wheel_radius and base.axle_track:
        # (left, right) wheel rates and torques from the unicycle's (v, φ̇) and (F, T_φ).
        # Column-wise through the formulas (no input checks: a failed run's last row may be non-finite).
        r, b = base.wheel_radius, base.axle_track
        log["wheel_speeds"] = np.column_stack(DifferentialDrive.wheel_speeds(log["eta"].T, r, b)).reshape(size, 2)
        log["wheel_torques"] = np.column_stack(DifferentialDrive.wheel_torques(log["tau"].T, r, b)).reshape(size, 2)
    return log


def _make_monitor(station: Station, progress: bool):
    duration = station.scenario.duration
    state = {"last": time.perf_counter()}

    def monitor(context):
        x = context.get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(x)):
            return EventStatus.Failed(station.diagram, f"the state became non-finite at t = {context.get_time():.6g} s")
        now = time.perf_counter()
        if progress and now - state["last"] > 2.0:
            state["last"] = now
            print(f"  t = {context.get_time():8.3f} / {duration:g} s", file=sys.stderr, flush=True)
        return EventStatus.Succeeded()
    return monitor


def _advance(simulator, duration):
    """Initializes and runs the simulator.

    Returns:
        (status, reason, wall seconds of AdvanceTo) instead of an exception, so
        that whatever was computed is kept and written.
    """
    start = None
    status, reason = "ok", ""
    try:
        simulator.Initialize()
        start = time.perf_counter()
        simulator.AdvanceTo(duration)
    except KeyboardInterrupt:
        status, reason = "interrupted", "interrupted by the user (Ctrl-C)"
    except np.linalg.LinAlgError as e:
        status, reason = "failed", f"a mass matrix became singular ({e})"
    except Exception as e:   # the integrator gave up, a system raised, a value became non-finite
        text = str(e).strip()
        status, reason = "failed", (text.splitlines()[0] if text else type(e).__name__)
    return status, reason, 0.0 if start is None else time.perf_counter() - start


def saturation_time(t, tau, limits) -> float:
    """Seconds during which any actuator sat at its torque limit (left-sample rule)."""
    if limits is None or len(t) < 2:
        return 0.0
    saturated = np.any(np.abs(tau[:-1]) >= np.asarray(limits) * (1 - 1e-9), axis=1)
    return float(np.sum(np.diff(t)[saturated]))


def _finite_or_none(x):
    return float(x) if math.isfinite(x) else None   # JSON has no NaN


def summarize(station: Station, log: dict, status: str, reason: str, sim_time: float, wall: float,
              integrator) -> dict:
    scenario, robot = station.scenario, station.robot
    error = log["task_error"]
    have = len(error) > 0
    final = error[-1] if have else np.full(robot.terms.task_size, math.nan)
    limits = robot.description.actuators.torque_limits
    return {
        "status": status, "reason": reason,
        "failure_time_s": _finite_or_none(sim_time) if status != "ok" else None,
        "robot": robot.name, "formulation": scenario.formulation,
        "integration_scheme": scenario.simulator_config.integration_scheme,
        "accuracy": scenario.simulator_config.accuracy,
        "task_names": robot.task_names,
        "task_error_names": robot.task_error_names,   # final_task_error's rows
        "final_task_error": [_finite_or_none(x) for x in final],
        "final_task_error_norm": _finite_or_none(np.linalg.norm(final)),
        "peak_task_error_norm": _finite_or_none(np.max(np.linalg.norm(error, axis=1))) if have else None,
        # k = 0 (omnidirectional): no constraint, residual 0 by definition.
        "max_constraint_residual": _finite_or_none(np.max(np.abs(log["constraint_residual"]), initial=0.0))
        if have else None,
        "saturation_time_s": saturation_time(log["t"], log["tau"], limits),
        "sim_time_s": float(sim_time), "wall_time_s": wall,
        "realtime_factor": float(sim_time / wall) if wall > 0 else None,
        "steps": int(integrator.get_num_steps_taken()),
        "derivative_evaluations": int(integrator.get_num_derivative_evaluations()),
        "log_samples": int(len(log["t"])),
        **station.mismatch,   # model_mismatch (bool), model_mismatch_fields
    }


def write_outputs(out: Path, station: Station, result: "RunResult", meshcat) -> None:
    out.mkdir(parents=True, exist_ok=True)
    s, log, robot = result.summary, result.log, station.robot
    names = {"q_names": robot.position_names, "eta_names": robot.velocity_names,   # the columns, by name
             "task_names": robot.task_names, "task_error_names": robot.task_error_names}
    results.write_log(out, {**log, **{k: np.array(v) for k, v in names.items()}})
    results.plot_posture_error(out, log["t"], log["task_error"], robot.task_error_names, robot.task_units,
                               f"Posture error, {robot.name} ({station.scenario.formulation}, {s['status']})")
    if meshcat is not None:
        results.write_replay(out, meshcat)
    results.write_summary(out, s)


def run_scenario(scenario: Scenario, out_dir: str | Path | None = None, meshcat=None,
                 progress: bool = False, replay: bool = True) -> RunResult:
    """Builds, simulates and (with `out_dir`) writes summary.json, log.npz, the plot and replay.html.

    A run that fails or is interrupted is summarized and written all the same,
    with `status` "failed" or "interrupted", the reason and the time.

    Args:
        scenario: a loaded Scenario (scenario.load_scenario).
        out_dir: where the files go; None writes nothing.
        meshcat: a Meshcat to show the run in (and record replay.html from).
        replay: with `out_dir` and no `meshcat`, record replay.html through a
            localhost-only Meshcat on an ephemeral port, as `drake-mm simulate` does.

    Returns:
        RunResult with the summary dict and the log arrays.
    """
    if meshcat is None and replay and out_dir is not None:
        from drake_mm.meshcat_setup import start_meshcat
        meshcat = start_meshcat(host="localhost", port=0, quiet=True)
    station = build_station(scenario, meshcat)
    simulator = Simulator(station.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    integrator = simulator.get_mutable_integrator()
    if scenario.min_step_size > 0 and integrator.get_fixed_step_mode() is False:
        integrator.set_requested_minimum_step_size(scenario.min_step_size)
        integrator.set_throw_on_minimum_step_size_violation(True)
    context = simulator.get_mutable_context()
    set_initial_state(station, context)
    simulator.set_monitor(_make_monitor(station, progress))
    if station.visualizer is not None:
        station.visualizer.StartRecording()
    with np.errstate(all="ignore"):   # a diverging run reports its reason; no numpy warnings on the way
        status, reason, wall = _advance(simulator, scenario.duration)
    log = _collect_log(station, context)
    summary = summarize(station, log, status, reason, context.get_time(), wall, integrator)
    if station.visualizer is not None:
        station.visualizer.StopRecording()
        station.visualizer.PublishRecording()
    result = RunResult(summary=summary, log=log, out_dir=None if out_dir is None else Path(out_dir))
    if result.out_dir is not None:
        write_outputs(result.out_dir, station, result, meshcat)
    return result
