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

from drake_mm import atomic_io, interrupts, plots, results
from drake_mm.actuator_limits import saturation_time, velocity_limit_report
from drake_mm.run_log import StepRecorder, peak_error_norm, resample, slip_summary
from drake_mm.scenario import Scenario
from drake_mm.station import Station, build_station, set_initial_state
from drake_mm.viewer import LIVE_FRAME_RATE


@dataclasses.dataclass
class RunResult:
    summary: dict
    log: dict
    out_dir: Path | None


class RunMonitor:
    """The simulator's monitor, called after every step (and at Initialize).

    It stops a run whose state turns non-finite, records the step (run_log.StepRecorder),
    in the projection formulation puts q̇ back on Aᵀq̇ = 0 with the mass-weighted
    projector when the integrator's drift exceeds PROJECTION_THRESHOLD, draws the live
    viewer (throttled by wall time) and prints progress. None of it adds an event, so the
    steps are the integrator's alone.
    """

    # Drift (|Aᵀq̇|, m/s) above which a step's end velocity is projected. Below it the
    # Baumgarte term keeps the residual small without the extra derivative evaluation a
    # projected (changed) state costs the next step.
    PROJECTION_THRESHOLD = 1e-10

    def __init__(self, station: Station, simulator, progress: bool = False, live: bool = False):
        self.station, self.simulator = station, simulator
        self.recorder = StepRecorder(station)
        self.max_step_residual = 0.0   # max |Aᵀq̇| at step ends, before any projection
        self.projections = 0
        self._progress, self._live = progress, live and station.view is not None
        self._last_print = time.perf_counter()
        self._project = (station.scenario.formulation == "projection" and station.scenario.velocity_projection
                         and station.terms.constraint.num_constraints > 0)
        self._plant_context = None
        self._last_contacts = -math.inf

    def __call__(self, context):
        if self._plant_context is None:   # the simulator's context, bound on the first call
            root = self.simulator.get_mutable_context()
            self.recorder.bind(root)
            if self.station.scenario.formulation == "projection":
                self._plant_context = self.station.plant.GetMyMutableContextFromRoot(root)
            else:
                self._plant_context = False
        x = _state_vector(context)
        if not np.all(np.isfinite(x)):
            return EventStatus.Failed(self.station.diagram,
                                      f"the state became non-finite at t = {context.get_time():.6g} s")
        if self._plant_context is not False:
            self._check_constraint(x)
        self.recorder.record(context)
        if self._live:
            self.station.view.draw_live(context.get_time(), self.recorder.last_q(), self.recorder.last_eta())
            self._draw_contact_forces()
        now = time.perf_counter()
        if self._progress and now - self._last_print > 2.0:
            self._last_print = now
            print(f"  t = {context.get_time():8.3f} / {self.station.scenario.duration:g} s",
                  file=sys.stderr, flush=True)
        return EventStatus.Succeeded()

    def _draw_contact_forces(self):
        """Formulation contact: the contact forces in the live view, as often as the robot is drawn."""
        visualizer = self.station.systems.get("contact_visualizer")
        now = time.perf_counter()
        if visualizer is None or now - self._last_contacts < 1.0 / LIVE_FRAME_RATE:
            return
        self._last_contacts = now
        visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(self.simulator.get_context()))

    def _check_constraint(self, x):
        """x: the diagram's continuous state, which in this formulation is the plant's (q, q̇)."""
        plant, ctx, constraint = self.station.plant, self._plant_context, self.station.terms.constraint
        n = constraint.n
        q, v = x[:n], x[n:]
        A = constraint.constraint_matrix(q)
        residual = A.T @ v
        size = float(np.max(np.abs(residual), initial=0.0))
        self.max_step_residual = max(self.max_step_residual, size)
        if self._project and size > self.PROJECTION_THRESHOLD:
            # q̇⁺ = q̇ − D⁻¹A (AᵀD⁻¹A)⁻¹ Aᵀq̇: the consistent velocity closest in kinetic energy.
            X = np.linalg.solve(plant.CalcMassMatrix(ctx), A)
            plant.SetVelocities(ctx, v - X @ np.linalg.solve(A.T @ X, residual))
            self.projections += 1

    def log(self, log_period: float | None = None, per_step: dict | None = None) -> dict:
        """The per-step log (log_period 0) or its resampling (run_log.resample).

        Args:
            per_step: `log(0.0)` if the caller has it already (it is derived row by row).
        """
        station = self.station
        period = station.scenario.log_period if log_period is None else log_period
        per_step = self.recorder.arrays() if per_step is None else per_step
        source = station.systems["reference"]
        # r_d(t) exactly where the source can say it (a TaskReferenceSource); else linear between steps.
        exact = (lambda t: source.evaluate(t)[0]) if hasattr(source, "evaluate") else None
        return per_step if period <= 0 else resample(station.robot, per_step, period, exact)


def _state_vector(context) -> np.ndarray:
    """The diagram's state: continuous, or (formulation contact, a discrete plant) discrete."""
    if context.num_continuous_states():
        return context.get_continuous_state_vector().CopyToVector()
    discrete = context.get_discrete_state()
    return np.concatenate([discrete.get_vector(i).value() for i in range(discrete.num_groups())] or [np.zeros(0)])


def _advance(simulator, duration):
    """Initializes and runs the simulator.

    Returns:
        (status, reason, wall seconds of AdvanceTo) instead of an exception, so
        that whatever was computed is kept and written. Ctrl-C and (under the
        CLI, drake_mm.interrupts) SIGTERM stop the run as "interrupted".
    """
    start = None
    status, reason = "ok", ""
    try:
        simulator.Initialize()
        start = time.perf_counter()
        simulator.AdvanceTo(duration)
    except KeyboardInterrupt:
        status, reason = "interrupted", interrupts.reason()
    except np.linalg.LinAlgError as e:
        status, reason = "failed", f"a mass matrix became singular ({e})"
    except Exception as e:   # the integrator gave up, a system raised, a value became non-finite
        text = str(e).strip()
        status, reason = "failed", (text.splitlines()[0] if text else type(e).__name__)
    if status != "interrupted" and interrupts.requested():
        # A signal that arrived while shielded, or whose KeyboardInterrupt was raised inside a Python
        # callback of the C++ simulator (a LeafSystem, the monitor) and came back as another error.
        status, reason = "interrupted", interrupts.reason()
    return status, reason, 0.0 if start is None else time.perf_counter() - start


def _finite_or_none(x):
    return float(x) if math.isfinite(x) else None   # JSON has no NaN


def _reference_rate(station: Station):
    """ṙ_d(t) (right-continuous) of a TaskReferenceSource, else None (e.g. teleop's filter)."""
    source = station.systems.get("reference")
    return (lambda t: source.evaluate(t)[1]) if hasattr(source, "evaluate") else None


def summarize(station: Station, log: dict, status: str, reason: str, sim_time: float, wall: float,
              integrator, monitor: "RunMonitor | None" = None, log_samples: int | None = None,
              steps: int | None = None) -> dict:
    """The run's numbers, from the per-step `log` (so no output option changes them).

    A run that did not finish ("failed", "interrupted") has no final error (None; its last
    one is `last_task_error_norm`), and a run whose η broke its velocity limits by more than
    actuator_limits.VELOCITY_LIMIT_TOLERANCE has status "limit_exceeded"."""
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
        "status": status, "reason": reason,
        "failure_time_s": _finite_or_none(sim_time) if not finished else None,
        "robot": robot.name, "formulation": scenario.formulation,
        "integration_scheme": scenario.simulator_config.integration_scheme,
        "accuracy": scenario.simulator_config.accuracy,
        "task_names": robot.task_names,
        "task_error_names": robot.task_error_names,   # final_task_error's rows
        "final_task_error": [_finite_or_none(x) for x in final] if finished else None,
        "final_task_error_norm": _finite_or_none(np.linalg.norm(final)),
        "last_task_error_norm": _finite_or_none(np.linalg.norm(last)),
        # Between the steps too (run_log.peak_error_norm): a peak inside a long step is not missed.
        "peak_task_error_norm": _finite_or_none(peak_error_norm(robot, log, reference_rate=_reference_rate(station)))
        if have else None,
        # k = 0 (omnidirectional): no constraint, residual 0 by definition. At every step end, before
        # the projection formulation's velocity projection (the integrator's own drift).
        "max_constraint_residual": _finite_or_none(max(np.max(np.abs(log["constraint_residual"]), initial=0.0),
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


def write_outputs(out: Path, station: Station, result: "RunResult", meshcat) -> None:
    """log.npz, posture_error.png, replay.html, then summary.json (last: its presence means
    the rest is complete). A file that cannot be written (a full disk) is named in the summary's
    `output_errors`, its stale copy from an earlier run removed, and the status says "failed".

    Raises:
        OSError: only if summary.json itself cannot be written.
    """
    out.mkdir(parents=True, exist_ok=True)
    s, log, robot = result.summary, result.log, station.robot
    atomic_io.remove(out / results.SUMMARY)   # from here on an old summary would describe the wrong files
    names = {"q_names": robot.position_names, "eta_names": robot.velocity_names,   # the columns, by name
             "task_names": robot.task_names, "task_error_names": robot.task_error_names,
             **plots.run_units(robot)}                                            # and their units
    actuators = robot.description.actuators   # the limits the plots draw, where the description has them
    limits = {k: np.asarray(v, float) for k, v in (("eta_limits", actuators.velocity_limits),
                                                   ("tau_limits", actuators.torque_limits)) if v is not None}
    saved = {**log, **{k: np.array(v) for k, v in names.items()}, **limits}
    title = f"Posture error, {robot.name} ({station.scenario.formulation}, {s['status']})"
    writers = {"log.npz": lambda: results.write_log(out, saved),
               "posture_error.png": lambda: results.plot_posture_error(
                   out, log["t"], log["task_error"], robot.task_error_names, robot.task_units, title)} if log else {}
    if log and "wheel_lateral_slip" in log:   # formulation contact
        writers["wheel_slip.png"] = lambda: results.plot_wheel_slip(
            out, log["t"], log["wheel_lateral_slip"], log["wheel_longitudinal_slip"],
            f"Wheel slip, {robot.name} (contact, {s['status']})")
    if log:   # overview.png, task.png, ... (plots.py), each its own writer
        writers.update(plots.figure_writers(out, [plots.RunData(out.resolve().name, saved, s)]))
    for stale in ({"log.npz", "posture_error.png", "wheel_slip.png"} | set(plots.PLOT_FILES)) - set(writers):
        atomic_io.remove(out / stale)
    if meshcat is not None:
        writers["replay.html"] = lambda: results.write_replay(out, meshcat)
    else:
        atomic_io.remove(out / "replay.html")   # an earlier run's replay is not this run's
    files, problems = [], []
    for name, write in writers.items():
        try:
            write()
            files.append(name)
        except (OSError, MemoryError, ValueError) as e:   # ENOSPC, EFBIG, EACCES ...
            atomic_io.remove(out / name)
            problems.append(f"{name}: {' '.join(str(e).split()) or type(e).__name__}")
    s["files"] = files + [results.SUMMARY]
    s["output_errors"] = problems
    if problems:
        note = f"results could not be written ({'; '.join(problems)})"
        s["reason"] = f"{s['reason']}; {note}" if s["reason"] else note
        if s["status"] == "ok":
            s["status"] = "failed"
    results.write_summary(out, s)


def _failed_summary(station: Station, status: str, reason: str, sim_time: float, wall: float, error) -> dict:
    """The summary when the log itself could not be gathered: what is known, and why."""
    note = f"the log could not be gathered ({type(error).__name__}: {' '.join(str(error).split())})"
    return {"status": "failed" if status == "ok" else status, "reason": f"{reason}; {note}" if reason else note,
            "failure_time_s": _finite_or_none(sim_time), "robot": station.robot.name,
            "formulation": station.scenario.formulation, "final_task_error": None, "final_task_error_norm": None,
            "sim_time_s": float(sim_time), "wall_time_s": wall, **station.mismatch}


def prepare_simulator(station: Station, progress: bool = False, live: bool = False,
                      realtime_rate: float | None = None):
    """A Simulator for the station with the scenario's config, q0/η0 set and a RunMonitor.

    Args:
        live: draw `station.view` during the run (throttled by wall time; adds no events).
        realtime_rate: overrides simulator_config.target_realtime_rate (pacing only: the
            steps and numbers do not change).

    Returns:
        (simulator, monitor)
    """
    scenario = station.scenario
    simulator = Simulator(station.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    if realtime_rate is not None:
        simulator.set_target_realtime_rate(realtime_rate)
    integrator = simulator.get_mutable_integrator()
    if scenario.min_step_size > 0 and integrator.get_fixed_step_mode() is False:
        integrator.set_requested_minimum_step_size(scenario.min_step_size)
        integrator.set_throw_on_minimum_step_size_violation(True)
    set_initial_state(station, simulator.get_mutable_context())
    monitor = RunMonitor(station, simulator, progress=progress, live=live)
    simulator.set_monitor(monitor)
    return simulator, monitor


def run_scenario(scenario: Scenario, out_dir: str | Path | None = None, meshcat=None,
                 progress: bool = False, live: bool = False, realtime_rate: float | None = None,
                 replay: bool = True) -> RunResult:
    """Builds, simulates and (with `out_dir`) writes summary.json, log.npz, the plot and replay.html.

    A run that fails or is interrupted is summarized and written all the same,
    with `status` "failed" or "interrupted", the reason and the time.

    Args:
        scenario: a loaded Scenario (scenario.load_scenario).
        out_dir: where the files go; None writes nothing.
        meshcat: the motion is recorded into it after the run (its animation, and replay.html);
            with `live`, the robot is also drawn while it runs. Neither changes the numbers.
        live: draw in `meshcat` during the run (throttled by wall time).
        realtime_rate: pace the run (Drake's target_realtime_rate); None: the scenario's.
        replay: write replay.html (with `out_dir`); without `meshcat`, it is recorded through a
            localhost-only Meshcat on an ephemeral port, as `drake-mm simulate` does.

    Returns:
        RunResult with the summary dict and the log arrays (resampled when log_period > 0).
    """
    if meshcat is None and replay and out_dir is not None:
        from drake_mm.meshcat_setup import start_meshcat
        meshcat = start_meshcat(host="localhost", port=0, quiet=True)
    station = build_station(scenario, meshcat)
    simulator, monitor = prepare_simulator(station, progress, live, realtime_rate)
    context = simulator.get_context()
    with np.errstate(all="ignore"):   # a diverging run reports its reason; no numpy warnings on the way
        status, reason, wall = _advance(simulator, scenario.duration)
    # From here on a signal is recorded, not raised: the results are written whole.
    with interrupts.shielded():
        try:
            per_step = monitor.log(0.0)
            log = monitor.log(per_step=per_step)
            discrete = scenario.formulation == "contact"   # a discrete plant: no integrator steps
            summary = summarize(station, per_step, status, reason, context.get_time(), wall,
                                simulator.get_integrator(), monitor, log_samples=len(log["t"]),
                                steps=simulator.get_num_steps_taken() if discrete else None)
        except Exception as e:   # never lose the run's summary to a bug in gathering its log
            per_step = log = {}
            summary = _failed_summary(station, status, reason, context.get_time(), wall, e)
        if station.view is not None and per_step:
            station.view.record(per_step)
        result = RunResult(summary=summary, log=log, out_dir=None if out_dir is None else Path(out_dir))
        if result.out_dir is not None:
            write_outputs(result.out_dir, station, result, meshcat if replay and per_step else None)
    return result
