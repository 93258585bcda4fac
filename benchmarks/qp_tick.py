"""What one tick of the task-space QP costs, beside the analytic controller (ID + RAC) at the same inputs.

For the paper robot and TIAGo (their bundled scenarios, `controller: {kind: qp}`): each controller alone,
its inputs fixed at the scenario's initial state (moved by 1e-9 per call, so that every call recomputes the
model and the tick, as a new sample does) and the reference at t = 1 s. Three costs, medians over interleaved
rounds of µs per call:
  - `qp`: a tick as the run has it (the unconstrained optimum checked against the bounds, the solver only
    when one would be violated);
  - `qp_bound_active`: a tick with one torque bound active (the heading's, met through redundancy), as
    run: the active-set solve, OSQP only if it does not settle;
  - `qp_solved`: a tick that solves the program through OSQP every time (`solve_every_tick`);
  - `analytic`: ResolvedAcceleration + ReducedInverseDynamics, the paper's cascade (eq. 9-11).
Each is fed by one ModelAtStateEvaluator, as the station feeds it in a run, so the three include the same
model evaluation. Targets (issue 22): a QP tick ≤ 100 µs for the paper robot, ≤ 300 µs for TIAGo, as run and with a bound
active.
"""

import dataclasses
import statistics
import time

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_mm.scenario.loading import load_scenario
from drake_mm.station.closed_loop import make_controller, make_qp_controller, make_reference
from drake_mm.station.station import make_station
from drake_mm.systems import references
from drake_mm.systems.model_at_state import ModelAtStateEvaluator
from drake_mm.systems.qp_controller import TICK_SOLVED, TaskSpaceQpController

TARGETS_US = {"paper_5dof": 100.0, "tiago": 300.0}
REFERENCE_TIME = 1.0   # s: on the paper example's line, where the reference moves


def _with_model(station, controller) -> Diagram:
    """`controller` fed by one ModelAtStateEvaluator, as the station feeds it in a run: every controller
    pays for one model evaluation per tick."""
    builder = DiagramBuilder()
    model = builder.AddSystem(ModelAtStateEvaluator(station.controller_plant, station.controller_plant_model,
                                                    "reduced"))
    builder.AddSystem(controller)
    builder.ExportInput(model.GetInputPort("state"), "reduced_state")
    builder.ConnectInput("reduced_state", controller.GetInputPort("reduced_state"))
    builder.Connect(model.GetOutputPort("model_at_state"), controller.GetInputPort("model_at_state"))
    builder.ExportInput(controller.GetInputPort("task_reference"), "task_reference")
    builder.ExportOutput(controller.GetOutputPort("actuation"), "actuation")
    return builder.Build()


def _with_active_torque_bound(station, rate: float, x0, reference) -> TaskSpaceQpController:
    """The scenario's QP with the heading's torque bounded at half what the unconstrained tick asks at x0
    (the other torques at twice theirs): one active bound that redundancy can meet (the base's turning
    torque, as in tests/test_qp_controller.py), the tick a QP is for."""
    qp = make_qp_controller(station, rate)
    context = qp.CreateDefaultContext()
    qp.GetInputPort("reduced_state").FixValue(context, x0)
    qp.GetInputPort("task_reference").FixValue(context, reference)
    bound = 2.0 * np.abs(qp.GetOutputPort("actuation").Eval(context)) + 1e-3
    bound[1] *= 0.25
    limits = dataclasses.replace(qp.limits, torque_lower=-bound, torque_upper=bound)
    bounded = TaskSpaceQpController(station.controller_plant, station.controller_plant_model,
                                    station.scenario.controller, station.q0, limits, period=1.0 / rate)
    check = bounded.CreateDefaultContext()
    bounded.GetInputPort("reduced_state").FixValue(check, x0)
    bounded.GetInputPort("task_reference").FixValue(check, reference)
    assert bounded.GetOutputPort("qp_status").Eval(check)[0] == TICK_SOLVED, "the bound should be active"
    return bounded


def _caller(system, x0: np.ndarray, reference: np.ndarray):
    """A callable evaluating `system`'s actuation at state x0 moved by 1e-9 i (a new state each call)."""
    context = system.CreateDefaultContext()
    system.GetInputPort("task_reference").FixValue(context, reference)
    state = system.GetInputPort("reduced_state")
    actuation = system.GetOutputPort("actuation")
    x = x0.copy()

    def call(i):
        x[0] = x0[0] + 1e-9 * i
        state.FixValue(context, x)
        actuation.Eval(context)
    return call


def _median_us(functions: dict, calls: int, rounds: int) -> dict:
    """Median over rounds of µs per call, the functions interleaved within each round (a busy machine
    shifts them alike)."""
    samples = {name: [] for name in functions}
    for f in functions.values():
        f(0)   # first call: allocations, the programs' first solve
    for _ in range(rounds):
        for name, f in functions.items():
            start = time.perf_counter()
            for i in range(calls):
                f(i + 1)
            samples[name].append((time.perf_counter() - start) / calls * 1e6)
    return {name: statistics.median(v) for name, v in samples.items()}


def qp_tick_costs(robot: str, calls: int = 200, rounds: int = 5) -> dict:
    """µs per tick of the QP (as run, and solving), of the analytic controller, and the target, for the
    bundled scenario `robot`."""
    scenario = load_scenario(robot, "{controller: {kind: qp}}")
    station = make_station(scenario)
    rate = scenario.controller.sample_rate()
    x0 = np.concatenate([station.q0, station.eta0])
    source = references.TaskReferenceSource(make_reference(scenario, station.controller_robot.task_pose(station.q0)))
    reference = np.concatenate(source.evaluate(REFERENCE_TIME))
    rac_station = make_station(load_scenario(robot, "{controller: {kind: rac}}"))
    controllers = {"qp": (station, make_qp_controller(station, rate)),
                   "qp_bound_active": (station, _with_active_torque_bound(station, rate, x0, reference)),
                   "qp_solved": (station, make_qp_controller(station, rate, solve_every_tick=True)),
                   "analytic": (rac_station, make_controller(rac_station))}
    times = _median_us({name: _caller(_with_model(*pair), x0, reference) for name, pair in controllers.items()},
                       calls, rounds)
    target = TARGETS_US.get(robot, np.inf)
    return {**times, "target_us": TARGETS_US.get(robot), "rate_hz": rate,
            # The target holds when every kind of tick meets it, as run and with a bound active.
            "meets_target": bool(max(times["qp"], times["qp_bound_active"]) <= target)}


def run_qp_tick(quick: bool = False) -> dict:
    """The paper robot's and TIAGo's tick costs (TIAGo only where example-robot-data is installed)."""
    calls, rounds = (60, 3) if quick else (200, 5)
    out = {"paper_5dof": qp_tick_costs("paper_5dof", calls, rounds)}
    try:
        out["tiago"] = qp_tick_costs("tiago", calls, rounds)
    except Exception as e:   # noqa: BLE001 - TIAGo's URDF comes from an optional package: say why it is absent
        out["tiago"] = {"skipped": f"{type(e).__name__}: {e}"}
    return out


def format_qp_tick(r: dict) -> list[str]:
    """The table's lines."""
    lines = ["  task-space QP, one tick (median us; the analytic ID + RAC at the same inputs):",
             "    robot        as run  bound active  OSQP every tick   analytic   target   met"]
    for robot, row in r.items():
        if "skipped" in row:
            lines.append(f"    {robot:11s}  skipped ({row['skipped']})")
            continue
        lines.append(f"    {robot:11s} {row['qp']:7.1f} {row['qp_bound_active']:13.1f} {row['qp_solved']:16.1f} "
                     f"{row['analytic']:10.1f} {row['target_us']:8.0f}   {'yes' if row['meets_target'] else 'no'}")
    return lines
