"""Runs a station on Drake's Simulator: the simulator, its monitor, and how a run ends.

A run that fails (the integrator gives up, a value turns non-finite), ends in a bug, or is
interrupted still yields everything it computed up to that time (`gather`); sim/run.py writes it.
"""

import math
import sys
import time

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from drake_mm.sim.log import StepRecorder, resample
from drake_mm.sim.outcome import RunOutcome, bug_reason, guarded
from drake_mm.sim.summary import RunFacts, measure
from drake_mm.station.closed_loop import ClosedLoop
from drake_mm.viz.viewer import LIVE_FRAME_RATE, RobotView


# Integration schemes whose last stage is at the step's end (t + h, x_{n+1}) (measured with a
# counting system: the monitor's port reads then hit Drake's cache).
FIRST_SAME_AS_LAST = ("bogacki_shampine3", "runge_kutta5")


class RunMonitor:
    """The simulator's monitor, called after every step (and at Initialize); it only observes.

    It stops a run whose state turns non-finite, records the step's (t, x) (sim/log.StepRecorder:
    a copy; the log's values are evaluated at those states after the run, or read from the
    cache of a first-same-as-last scheme's last stage), draws the live viewer (throttled by
    wall time) and prints progress. It never writes to
    the context (Drake hands a monitor a const one): the physics, the projection
    formulation's drift correction included, is in the diagram (systems/projection.py). None
    of it adds an event, so the steps are the integrator's alone.
    """

    def __init__(self, station: ClosedLoop, simulator, progress: bool = False, live: bool = False,
                 view: RobotView | None = None, eager_log: bool = False):
        """Args:
            eager_log: read the log's ports at every step end (StepRecorder `eager`) instead of
                evaluating them after the run: the same numbers, at a full evaluation per step.
        """
        self.station, self.simulator = station, simulator
        self.recorder = StepRecorder(station, eager=eager_log)
        self._bound = False
        self._view = view
        self._progress, self._live = progress, live and view is not None
        self._last_print = time.perf_counter()
        self._last_contacts = -math.inf

    def __call__(self, context):
        if not self._bound:   # the simulator's context, bound on the first call
            self.recorder.bind(self.simulator.get_context())
            self._bound = True
        if not self.recorder.record(context):
            return EventStatus.Failed(self.station.diagram,
                                      f"the state became non-finite at t = {context.get_time():.6g} s")
        if self._live:
            self._view.draw_live(context.get_time(), *self.recorder.current(context))
            self._draw_contact_forces()
        if self._progress:
            now = time.perf_counter()
            if now - self._last_print > 2.0:
                self._last_print = now
                print(f"  t = {context.get_time():8.3f} / {self.station.scenario.duration:g} s",
                      file=sys.stderr, flush=True)
        return EventStatus.Succeeded()

    def _draw_contact_forces(self):
        """Formulation contact: the contact forces in the live view, as often as the robot is drawn."""
        visualizer = self.station.contact_visualizer
        now = time.perf_counter()
        if visualizer is None or now - self._last_contacts < 1.0 / LIVE_FRAME_RATE:
            return
        self._last_contacts = now
        visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(self.simulator.get_context()))

    def log(self, log_period: float | None = None, per_step: dict | None = None) -> dict:
        """The per-step log (log_period 0) or its resampling (sim/log.resample).

        Args:
            per_step: `log(0.0)` if the caller has it already (it is derived row by row).
        """
        station = self.station
        period = station.scenario.log_period if log_period is None else log_period
        per_step = self.recorder.arrays() if per_step is None else per_step
        source = station.reference
        # r_d(t) exactly where the source can say it (a TaskReferenceSource); else linear between steps.
        exact = (lambda t: source.evaluate(t)[0]) if hasattr(source, "evaluate") else None
        return per_step if period <= 0 else resample(station.robot, per_step, period, exact)


def advance(simulator, duration: float) -> tuple[RunOutcome, float]:
    """Initializes and runs the simulator to `duration`.

    Returns:
        (how the run ended, wall seconds of AdvanceTo). A failure or a bug is recorded in the
        RunOutcome rather than raised (sim/outcome.guarded), so that whatever was computed is
        kept and written; the caller raises a bug afterwards (`RunOutcome.raise_if_bug`).
    """
    start = None
    with guarded() as outcome:
        simulator.Initialize()
        # Pacing (target_realtime_rate) counts from here, not from Initialize's start: its first
        # evaluations and the live view's first drawing are set-up, not simulated time.
        simulator.ResetStatistics()
        start = time.perf_counter()
        simulator.AdvanceTo(duration)
    return outcome, 0.0 if start is None else time.perf_counter() - start


def gather(station: ClosedLoop, simulator, monitor: "RunMonitor", outcome: RunOutcome, wall: float):
    """The run's facts (for its summary, summary.summarize), per-step log and (log_period) sampled
    log, whatever its outcome.

    A bug while gathering the log is recorded in `outcome` (status "error") and the facts say
    what is known: the run's summary is never lost to it.

    Returns:
        (RunFacts, per-step log, log); both logs are {} if the log could not be gathered.
    """
    context = simulator.get_context()
    try:
        per_step = monitor.log(0.0)
        log = monitor.log(per_step=per_step)
        discrete = station.formulation.discrete   # a discrete plant: no integrator steps
        facts = measure(station, per_step, outcome.status, outcome.reason, context.get_time(), wall,
                        simulator.get_integrator(), log_samples=len(log["t"]),
                        steps=simulator.get_num_steps_taken() if discrete else None, exception=outcome.exception,
                        task_rate=monitor.recorder.task_rate)
    except Exception as e:   # a bug in gathering the log
        note = f"the log could not be gathered ({bug_reason(e)})"
        outcome.record("error", f"{outcome.reason}; {note}" if outcome.reason else note, e)
        per_step = log = {}
        facts = RunFacts(station, outcome.status, outcome.reason, outcome.exception, context.get_time(), wall)
    return facts, per_step, log


def prepare_simulator(station: ClosedLoop, progress: bool = False, live: bool = False,
                      realtime_rate: float | None = None, view: RobotView | None = None,
                      eager_log: bool = False):
    """A Simulator for the station with the scenario's config, q0/η0 set and a RunMonitor.

    Args:
        live: draw `view` during the run (throttled by wall time; adds no events).
        view: the runner's RobotView of the robot (viz/viewer.py), if any.
        realtime_rate: overrides simulator_config.target_realtime_rate (pacing only: the
            steps and numbers do not change).
        eager_log: the monitor reads the log's ports at every step (RunMonitor); the same log.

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
    station.set_initial_state(simulator.get_mutable_context())
    # A first-same-as-last scheme's last stage is evaluated at the step's end state, so the ports'
    # values there are in Drake's cache when the monitor reads them: reading costs no evaluation.
    # Other schemes (runge_kutta3) would evaluate again: their states are evaluated after the run.
    free = scenario.simulator_config.integration_scheme in FIRST_SAME_AS_LAST
    monitor = RunMonitor(station, simulator, progress=progress, live=live, view=view, eager_log=eager_log or free)
    simulator.set_monitor(monitor)
    return simulator, monitor
