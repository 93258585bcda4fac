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
    residual = np.array([robot.constraint_residual(qi, vi) for qi, vi in zip(q, v)]).reshape(size, -1)
    return {"t": t, "q": q, "v": v, "eta": est[:size, n:].reshape(size, m), "r": r, "r_des": r_des,
            "task_error": error, "tau": tau[:size].reshape(size, m), "constraint_residual": residual}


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


def run_scenario(scenario: Scenario, out_dir: str | Path | None = None, meshcat=None,
                 progress: bool = False) -> RunResult:
    """Builds, simulates and (with `out_dir`) writes summary.json, log.npz, the plot and replay.html.

    Returns:
        RunResult with the summary dict and the log arrays.
    """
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
    status, reason = "ok", ""
    simulator.Initialize()
    start = time.perf_counter()
    try:
        simulator.AdvanceTo(scenario.duration)
    except KeyboardInterrupt:
        status, reason = "interrupted", "interrupted by the user (Ctrl-C)"
    except RuntimeError as e:
        status, reason = "failed", str(e).strip().splitlines()[0] if str(e).strip() else repr(e)
    wall = time.perf_counter() - start
    log = _collect_log(station, context)
    sim_time = context.get_time()
    error = log["task_error"]
    norms = np.linalg.norm(error, axis=1) if len(error) else np.array([math.nan])
    final = error[-1] if len(error) else np.full(station.robot.terms.task_size, math.nan)
    summary = {
        "status": status, "reason": reason,
        "robot": station.robot.name, "formulation": scenario.formulation,
        "integration_scheme": scenario.simulator_config.integration_scheme, "accuracy": scenario.simulator_config.accuracy,
        "task_names": station.robot.task_names,
        "final_task_error": [float(x) for x in final],
        "final_task_error_norm": float(np.linalg.norm(final)),
        "peak_task_error_norm": float(np.max(norms)),
        "max_constraint_residual": float(np.max(np.abs(log["constraint_residual"]))) if len(error) else math.nan,
        "sim_time_s": float(sim_time), "wall_time_s": wall,
        "realtime_factor": float(sim_time / wall) if wall > 0 else math.inf,
        "steps": int(integrator.get_num_steps_taken()),
        "derivative_evaluations": int(integrator.get_num_derivative_evaluations()),
        "log_samples": int(len(log["t"])),
    }
    if station.visualizer is not None:
        station.visualizer.StopRecording()
        station.visualizer.PublishRecording()
    out = None
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        results.write_log(out, log)
        results.plot_posture_error(out, log["t"], error, station.robot.task_names, station.robot.task_units,
                                   f"Posture error, {station.robot.name} ({scenario.formulation}, {status})")
        if meshcat is not None:
            results.write_replay(out, meshcat)
        results.write_summary(out, summary)
    return RunResult(summary=summary, log=log, out_dir=out)
