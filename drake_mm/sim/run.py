"""Runs a scenario and writes what it leaves behind: summary.json, log.npz, the plots, replay.html
and, for a run that raised, traceback.txt.

A run that fails or is interrupted is summarized and written all the same, with `status`
"failed" or "interrupted", the reason and the time. A run that ends in a bug (status "error",
sim/outcome) is written too, and then its exception is raised again.
"""

import dataclasses
from pathlib import Path

import numpy as np

from drake_mm.io import atomic_io, interrupts
from drake_mm.viz import plots
from drake_mm.sim import results
from drake_mm.viz.meshcat import start_recording_meshcat
from drake_mm.viz.plot_data import RunData, run_units
from drake_mm.sim.outcome import TRACEBACK, RunOutcome, write_traceback
from drake_mm.scenario.config import Scenario
from drake_mm.sim.simulator import advance, gather, prepare_simulator
from drake_mm.sim.summary import RunFacts, Written, summarize
from drake_mm.station.closed_loop import ClosedLoop, build_closed_loop
from drake_mm.viz.viewer import RobotView


@dataclasses.dataclass
class RunResult:
    summary: dict
    log: dict
    out_dir: Path | None


def run_scenario(scenario: Scenario, out_dir: str | Path | None = None, meshcat=None,
                 progress: bool = False, live: bool = False, realtime_rate: float | None = None,
                 replay: bool = True) -> RunResult:
    """Builds, simulates and (with `out_dir`) writes summary.json, log.npz, the plots and replay.html.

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

    Raises:
        The exception of a run that ended in a bug (not RuntimeError, which is a failed run),
        after its results and traceback.txt are written.
    """
    if meshcat is None and replay and out_dir is not None:
        meshcat = start_recording_meshcat()
    return run_closed_loop(build_closed_loop(scenario, meshcat=meshcat), out_dir, progress, live, realtime_rate,
                           replay, meshcat)


def run_closed_loop(station: ClosedLoop, out_dir: str | Path | None = None, progress: bool = False,
                    live: bool = False, realtime_rate: float | None = None, replay: bool = True,
                    meshcat=None) -> RunResult:
    """run_scenario for a closed loop already built (station.build_closed_loop, e.g. with a controller
    or reference of the caller's); with `meshcat` the robot is drawn there (viz/viewer.py RobotView:
    live, and the replay recorded after the run)."""
    # The scenario's r_d(t) is drawn from the trajectory; a reference of the caller's from the log.
    view = None if meshcat is None else RobotView(station.robot.description, meshcat, station.scenario.duration,
                                                  reference=station.trajectory)
    simulator, monitor = prepare_simulator(station, progress, live, realtime_rate, view)
    outcome, wall = advance(simulator, station.scenario.duration)
    # From here on a signal is recorded, not raised: the results are written whole.
    with interrupts.shielded():
        facts, per_step, log = gather(station, simulator, monitor, outcome, wall)
        if view is not None and per_step:
            view.record(per_step)
        out = None if out_dir is None else Path(out_dir)
        if out is None:
            summary = summarize(facts)
        else:
            meshcat = view.meshcat if replay and per_step and view is not None else None
            summary = write_outputs(out, station, facts, log, meshcat, outcome)
        result = RunResult(summary=summary, log=log, out_dir=out)
    outcome.raise_if_bug()
    return result


def write_outputs(out: Path, station: ClosedLoop, facts: RunFacts, log: dict, meshcat,
                  outcome: RunOutcome | None = None) -> dict:
    """log.npz, the plots, replay.html, traceback.txt, then summary.json (last: its presence means
    the rest is complete). A file that cannot be written (a full disk) has its stale copy from an
    earlier run removed and is passed to summary.summarize, which names it in `output_errors` and
    says "failed".

    Returns:
        The summary, as written to summary.json.

    Raises:
        OSError: only if summary.json itself cannot be written.
    """
    out.mkdir(parents=True, exist_ok=True)
    robot = station.robot
    s = summarize(facts)   # the run's, for the plots' titles: written files cannot change what they show
    atomic_io.remove(out / results.SUMMARY)   # from here on an old summary would describe the wrong files
    names = {"q_names": robot.position_names, "eta_names": robot.velocity_names,   # the columns, by name
             "task_names": robot.task_names, "task_error_names": robot.task_error_names,
             **run_units(robot)}                                                  # and their units
    actuators = robot.description.actuators   # the limits the plots draw, where the description has them
    lower, upper = robot.description.position_limits()
    position = (lower, upper) if np.isfinite(lower).any() or np.isfinite(upper).any() else (None, None)
    limits = {k: np.asarray(v, float) for k, v in (("eta_limits", actuators.velocity_limits),
                                                   ("tau_limits", actuators.torque_limits),
                                                   ("q_lower", position[0]), ("q_upper", position[1]))
              if v is not None}
    saved = {**log, **{k: np.array(v) for k, v in names.items()}, **limits}
    title = f"Posture error, {robot.name} ({station.scenario.formulation}, {s['status']})"
    writers = {"log.npz": lambda: results.write_log(out, saved),
               "posture_error.png": lambda: plots.plot_posture_error(
                   out, log["t"], log["task_error"], robot.task_error_names, robot.task_units, title)} if log else {}
    if log and "wheel_lateral_slip" in log:   # formulation contact
        writers["wheel_slip.png"] = lambda: plots.plot_wheel_slip(
            out, log["t"], log["wheel_lateral_slip"], log["wheel_longitudinal_slip"],
            f"Wheel slip, {robot.name} (contact, {s['status']})")
    if log:   # overview.png, task.png, ... (viz/plots.py), each its own writer
        writers.update(plots.figure_writers(out, [RunData(out.resolve().name, saved, s)]))
    for stale in ({"log.npz", "posture_error.png", "wheel_slip.png"} | set(plots.PLOT_FILES)) - set(writers):
        atomic_io.remove(out / stale)
    if meshcat is not None:
        writers["replay.html"] = lambda: results.write_replay(out, meshcat)
    else:
        atomic_io.remove(out / "replay.html")   # an earlier run's replay is not this run's
    if outcome is not None and outcome.traceback:
        writers[TRACEBACK] = lambda: write_traceback(out, outcome)
    else:
        atomic_io.remove(out / TRACEBACK)
    files, problems = [], []
    for name, write in writers.items():
        try:
            write()
            files.append(name)
        except (OSError, MemoryError, ValueError) as e:   # ENOSPC, EFBIG, EACCES ...
            atomic_io.remove(out / name)
            problems.append(f"{name}: {' '.join(str(e).split()) or type(e).__name__}")
    summary = summarize(facts, Written(tuple(files), tuple(problems)))
    results.write_summary(out, summary)
    return summary
