"""`drake-mm teleop SCENARIO_OR_ROBOT`: move the task-space target live, from Meshcat sliders or a gamepad.

The closed loop is the scenario's (station.build_closed_loop: inverse dynamics + RAC, projection
or reduced), with the reference source replaced by `TeleopReference`:

* every 1/`update_rate` s (discrete update) it reads one Meshcat slider per row of the task
  vector r (x_e, y_e, psi_e for the paper robot; the slider range is r(q0) ± 1.5 m, ± π rad)
  and, if Meshcat sees a gamepad (`Meshcat.GetGamepad().index is not None`), integrates the
  sticks as rates into the same target, writing it back to the sliders;
* r_d follows the target through a critically damped second-order filter
  r̈_d = ω²(target − r_d) − 2ω ṙ_d (continuous state (r_d, ṙ_d), ω = `filter_omega`, default
  4 rad/s), so (r_d, ṙ_d, r̈_d) is smooth and consistent and the RAC's error dynamics hold;
  `filter_omega = 0` passes the target straight through with ṙ_d = r̈_d = 0 (a step).

Gamepad mapping (standard layout): left stick x → row 0 (x_e) at +`GAMEPAD_SPEED[0]`/s to the
right, left stick up → row 1 (y_e), right stick x → row 2 (psi_e or z_e), right stick up →
row 3 (if the task has one); dead zone 0.15; button 0 (A / cross) resets the target to r(q0).
A green sphere in Meshcat marks the target position; the "Stop teleop" button ends the run.
"""

import dataclasses
import json
import math
import sys
import time

import numpy as np
from pydrake.geometry import Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

GAMEPAD_DEAD_ZONE = 0.15
GAMEPAD_SPEED = (0.3, 0.3, 1.0, 0.3, 1.0, 1.0)   # per task row, units/s at full stick
STOP_BUTTON = "Stop teleop"
TARGET_PATH = "/drake_mm/teleop_target"


def slider_name(name: str, unit: str) -> str:
    return f"target {name} [{unit}]"


def gamepad_target(target, axes, buttons, r0, period, lo, hi) -> np.ndarray:
    """The target after one update period of gamepad input.

    Button 0 resets to r0; otherwise stick axis i moves task row i at GAMEPAD_SPEED[i]
    (sticks report up as −1, hence the signs) outside a dead zone; the result is clipped
    to the sliders' range [lo, hi].
    """
    target = np.array(target, dtype=float)
    buttons = list(buttons)
    if buttons and buttons[0] > 0.5:
        target = np.array(r0, dtype=float)
    else:
        axes = np.asarray(axes, float)
        signs = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
        for row in range(min(len(target), len(axes))):
            value = axes[row] * signs[row]
            if abs(value) > GAMEPAD_DEAD_ZONE:
                target[row] += value * GAMEPAD_SPEED[row] * period
    return np.clip(target, lo, hi)


class TeleopReference(LeafSystem):
    """Output `task_reference` (r_d, ṙ_d, r̈_d) from Meshcat sliders / a gamepad (see module doc)."""

    def __init__(self, meshcat, names, units, r0, filter_omega: float = 4.0, update_rate: float = 50.0,
                 marker_height: float | None = None, position_rows: int = 2):
        super().__init__()
        self._meshcat = meshcat
        self._r0 = np.asarray(r0, float).copy()
        p = self._p = len(self._r0)
        self._omega = float(filter_omega)
        self._period = 1.0 / update_rate
        self.slider_names = [slider_name(n, u) for n, u in zip(names, units)]
        self._lo = np.array([r - (math.pi if u == "rad" else 1.5) for r, u in zip(self._r0, units)])
        self._hi = np.array([r + (math.pi if u == "rad" else 1.5) for r, u in zip(self._r0, units)])
        for name, value, lo, hi in zip(self.slider_names, self._r0, self._lo, self._hi):
            meshcat.AddSlider(name, float(lo), float(hi), 1e-4, float(value))
        meshcat.AddButton(STOP_BUTTON)
        self._marker_height, self._position_rows = marker_height, position_rows
        meshcat.SetObject(TARGET_PATH, Sphere(0.03), Rgba(0.1, 0.8, 0.2, 0.6))
        self._show_marker(self._r0)
        self._target = self.DeclareDiscreteState(self._r0)
        self.DeclareContinuousState(BasicVector(np.concatenate([self._r0, np.zeros(p)])))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("task_reference", 3 * p, self._calc,
                                     {self.xc_ticket(), self.xd_ticket()})

    @property
    def meshcat(self):
        return self._meshcat

    def target(self, context) -> np.ndarray:
        """The target read at the last update (the filter's input), in this system's context."""
        return context.get_discrete_state(self._target).get_value()

    def _show_marker(self, target):
        xyz = np.zeros(3)
        k = min(self._position_rows, 3)
        xyz[:k] = target[:k]
        if k < 3:
            xyz[2] = self._marker_height or 0.0
        self._meshcat.SetTransform(TARGET_PATH, RigidTransform(xyz))

    def read_target(self, previous=None) -> np.ndarray:
        """The target from the sliders, moved by the gamepad's sticks if one is connected."""
        target = np.array([self._meshcat.GetSliderValue(n) for n in self.slider_names])
        pad = self._meshcat.GetGamepad()
        if pad.index is not None:
            target = gamepad_target(target, pad.axes, pad.button_values, self._r0, self._period, self._lo, self._hi)
            for name, value in zip(self.slider_names, target):
                self._meshcat.SetSliderValue(name, float(value))
        return target

    def _update(self, context, discrete_state):
        target = self.read_target()
        discrete_state.set_value(self._target, target)
        self._show_marker(target)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        p = self._p
        derivatives.get_mutable_vector().SetFromVector(np.concatenate([x[p:], self._acceleration(context, x)]))

    def _acceleration(self, context, x):
        p, w = self._p, self._omega
        if w <= 0.0:
            return np.zeros(p)
        target = self.target(context)
        return w * w * (target - x[:p]) - 2.0 * w * x[p:]

    def _calc(self, context, output):
        x = context.get_continuous_state_vector().CopyToVector()
        p = self._p
        if self._omega <= 0.0:
            target = self.target(context)
            output.SetFromVector(np.concatenate([target, np.zeros(2 * p)]))
            return
        output.SetFromVector(np.concatenate([x, self._acceleration(context, x)]))


@dataclasses.dataclass
class TeleopResult:
    status: str        # ok | interrupted | stopped (the Meshcat button) | failed (sim/outcome)
    reason: str
    sim_time: float
    wall_time: float
    target: np.ndarray  # the last target read from the sliders / gamepad
    log: dict           # simulate.RunMonitor.log(): t, q, r, r_des (filtered), task_error, ...

    def summary(self) -> dict:
        r = self.log["r"]
        final_error = (self.target - r[-1]) if len(r) else np.full(len(self.target), math.nan)
        return {"status": self.status, "reason": self.reason, "sim_time_s": self.sim_time,
                "wall_time_s": self.wall_time, "target": self.target.tolist(),
                "final_pose": r[-1].tolist() if len(r) else None,
                "final_target_error_norm": float(np.linalg.norm(final_error))}


class Teleop:
    """The teleoperated closed loop: build it (sliders appear in `meshcat`), set sliders, `run`."""

    def __init__(self, scenario, meshcat, filter_omega: float = 4.0, update_rate: float = 50.0,
                 log_period: float = 0.02):
        from drake_mm.station.closed_loop import build_closed_loop
        from drake_mm.station.station import make_station
        from drake_mm.viz.viewer import RobotView
        scenario = dataclasses.replace(scenario, log_period=log_period)   # bounded logs for long sessions
        self.meshcat = meshcat
        # The station first: the sliders start at r(q0) of the model the controller tracks with.
        station = make_station(scenario, meshcat)
        robot, q0 = station.controller_robot, station.q0
        names = robot.task_names
        self.reference = TeleopReference(meshcat, names, robot.task_units, robot.task_pose(q0), filter_omega,
                                         update_rate, marker_height=float(robot.end_effector_pose(q0).translation()[2]),
                                         position_rows=3 if len(names) > 2 and names[2].endswith("z_e") else 2)
        self.reference.set_name("teleop_reference")
        self.loop = build_closed_loop(scenario, reference=self.reference, station=station)
        # No reference path to draw ahead: the target is wherever the sliders are.
        self.view = RobotView(station.description, meshcat, scenario.duration)
        self.slider_names = self.reference.slider_names

    def run(self, duration: float | None = None, realtime_rate: float = 1.0, chunk: float = 0.1,
            callback=None) -> TeleopResult:
        """Runs until `duration` s of simulated time (None: until Ctrl-C or the Stop button).

        Args:
            callback: called as callback(t) on this thread every `chunk` s of simulated time
                (Meshcat may only be used from the thread that made it); returning False stops.
        """
        from drake_mm.sim.outcome import guarded
        from drake_mm.sim.simulator import prepare_simulator
        # Drawn live from the run's monitor (throttled by wall time): no viewer events in the diagram.
        simulator, monitor = prepare_simulator(self.loop, live=True, realtime_rate=realtime_rate, view=self.view)
        context = simulator.get_mutable_context()
        clicks = self.meshcat.GetButtonClicks(STOP_BUTTON)
        start = time.perf_counter()
        end = math.inf if duration is None else float(duration)
        with guarded() as outcome:   # a singular target fails the run; a bug is raised below
            simulator.Initialize()
            simulator.ResetStatistics()   # pacing counts from here, as sim/simulator.advance does
            while context.get_time() < end:
                simulator.AdvanceTo(min(context.get_time() + chunk, end))
                if self.meshcat.GetButtonClicks(STOP_BUTTON) > clicks:
                    outcome.status, outcome.reason = "stopped", f"the {STOP_BUTTON!r} button"
                    break
                if callback is not None and callback(context.get_time()) is False:
                    outcome.status, outcome.reason = "stopped", "by the callback"
                    break
        outcome.raise_if_bug()
        wall = time.perf_counter() - start
        target = self.reference.target(self.reference.GetMyContextFromRoot(context)).copy()
        return TeleopResult(outcome.status, outcome.reason, context.get_time(), wall, target, monitor.log())


def load_teleop_scenario(target: str, scenario_text: str = ""):
    """The scenario `drake-mm teleop TARGET` runs, with `scenario_text` merged on top.

    TARGET is a scenario (a bundled name or a file, as for `drake-mm simulate`) or a robot
    (a bundled name or a description file): then the scenario defaults with `robot: TARGET`
    and gains of the default size per task row. The scenario's reference is not used
    (the sliders are the reference); for a robot it is a placeholder at r(0).
    """
    from drake_mm.scenario.controller_defaults import default_gains
    from drake_mm.model.robot import load_robot
    from drake_mm.scenario.loading import load_scenario, merge_scenario_text, target_kind
    if target_kind(target) == "scenario":
        return load_scenario(target, scenario_text)
    robot = load_robot(target)
    gains = default_gains(robot.plant_model.task_size)
    goal = robot.task_pose(np.zeros(robot.num_positions)).tolist()
    scenario = load_scenario(None, json.dumps({"robot": str(target), "reference": {"goal": goal},
                                               "controller": gains}))
    return merge_scenario_text(scenario, scenario_text) if scenario_text else scenario


def check_arguments(args) -> None:
    """--duration > 0, --filter-omega >= 0 and --realtime-rate >= 0, all finite (nan would
    end a run at once as "ok", or print invalid JSON); raises InputError naming the option."""
    from drake_mm.io.errors import InputError
    checks = (("--duration", args.duration, "a positive number of seconds (or leave it out: until Ctrl-C)",
               lambda x: x > 0), ("--filter-omega", args.filter_omega, "a non-negative rate in rad/s (0: no filter)",
                                  lambda x: x >= 0),
              ("--realtime-rate", args.realtime_rate, "a non-negative rate (0: as fast as possible)",
               lambda x: x >= 0))
    for option, value, expected, ok in checks:
        if value is not None and not (math.isfinite(value) and ok(value)):
            raise InputError(option, "", f"is {value:g}; expected {expected}")


def cmd_teleop(args) -> int:
    from drake_mm.cli.simulate import start_viewer
    check_arguments(args)   # before a Meshcat starts
    scenario = load_teleop_scenario(args.robot, args.scenario_text or "")
    meshcat = start_viewer(args, live=True)
    teleop = Teleop(scenario, meshcat, filter_omega=args.filter_omega)
    print(f"drake-mm: teleop: open {meshcat.web_url()} and move the sliders {teleop.slider_names} "
          f"(or a gamepad); Ctrl-C or the {STOP_BUTTON!r} button stops", file=sys.stderr, flush=True)
    result = teleop.run(args.duration, args.realtime_rate)
    print(json.dumps(result.summary(), indent=2))
    return 1 if result.status == "failed" else 0


def add_command(sub) -> None:
    from drake_mm.cli.simulate import add_meshcat_arguments, add_subcommand
    p = add_subcommand(sub, "teleop", cmd_teleop, "move the task-space target live from Meshcat sliders or a gamepad",
                       __doc__.split("\n\n")[0])
    p.add_argument("robot", metavar="scenario_or_robot",
                   help="bundled scenario or robot name (paper_5dof), a scenario .yaml (as for simulate; its "
                        "reference is replaced by the sliders) or a robot description .yaml")
    p.add_argument("--scenario_text", default="", help="YAML merged over the scenario, e.g. '{formulation: reduced}'")
    p.add_argument("--duration", type=float, default=None, metavar="T",
                   help="stop after T s of simulated time (default: run until Ctrl-C)")
    p.add_argument("--realtime-rate", type=float, default=1.0, metavar="R",
                   help="Simulator target_realtime_rate (default 1.0; 0: as fast as possible)")
    p.add_argument("--filter-omega", type=float, default=4.0, metavar="W",
                   help="ω (rad/s) of the critically damped filter from the slider target to r_d "
                        "(default 4; 0: no filter, r_d jumps to the target)")
    add_meshcat_arguments(p)
