"""The physics is in the diagram, the monitor only observes, and one function writes the summary.

The projection formulation's drift correction is ConstraintProjection's (a per-step discrete
update of its drift rate ρ, systems/projection.py), not the simulator monitor's: a Drake monitor
is handed a const context. summary.summarize decides the status and every field, the files that
could not be written included.
"""

import json
import math
import resource

import numpy as np
import pytest
from conftest import along, random_states
from pydrake.systems.framework import EventStatus

from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.sim.simulator import advance, gather, prepare_simulator
from drake_mm.sim.summary import Written, summarize
from drake_mm.station.closed_loop import build_closed_loop
from drake_mm.systems.projection import ConstraintProjection


def _state(context) -> np.ndarray:
    """Every number of a diagram context's state: continuous, then each discrete group."""
    discrete = context.get_discrete_state()   # (formulation contact: the discrete plant's state)
    return np.concatenate([context.get_continuous_state_vector().CopyToVector()]
                          + [discrete.get_vector(i).value() for i in range(discrete.num_groups())])


def _step_end_drift(station, simulator):
    """|Aᵀq̇| of the plant's state, read from the simulator's context (no write)."""
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    q, v = plant.GetPositions(plant_context), plant.GetVelocities(plant_context)
    return float(np.max(np.abs(station.plant_model.constraint.constraint_matrix(q).T @ v), initial=0.0))


@pytest.mark.parametrize("formulation, duration", [("projection", 1.0), ("reduced", 1.0), ("contact", 0.05)])
def test_the_run_monitor_leaves_the_state_as_the_integrator_left_it(formulation, duration):
    """The RunMonitor, wrapped: the state after it equals the state before it, at every step
    (a loose accuracy, so that every step drifts off Aᵀq̇ = 0 and a projecting monitor would act)."""
    station = build_closed_loop(load_scenario("paper_5dof", f"{{formulation: {formulation}, duration: {duration}, "
                                                        "simulator_config: {accuracy: 1e-3}}"))
    simulator, monitor = prepare_simulator(station)
    changed, calls = [], []

    def read_only(context):
        before = _state(context)
        status = monitor(context)
        after = _state(context)
        calls.append(context.get_time())
        if not np.array_equal(before, after, equal_nan=True):   # step_starts is NaN at first
            changed.append((context.get_time(), float(np.max(np.abs(after - before)))))
        return status

    simulator.set_monitor(read_only)
    outcome, _ = advance(simulator, station.scenario.duration)
    assert outcome.status == "ok", outcome.reason
    assert len(calls) > 10 and len(monitor.recorder) == len(calls)
    assert changed == []


def _drift_without_the_monitor(text: str) -> float:
    """The largest step-end |Aᵀq̇| of the paper robot's run whose monitor only reads the state: what
    the diagram alone holds."""
    station = build_closed_loop(load_scenario("paper_5dof", text))
    simulator, _ = prepare_simulator(station)
    drift = []

    def observe(context):
        drift.append(_step_end_drift(station, simulator))
        return EventStatus.Succeeded()

    simulator.set_monitor(observe)
    outcome, _ = advance(simulator, station.scenario.duration)
    assert outcome.status == "ok", outcome.reason
    assert len(drift) > 100
    return max(drift)


def test_the_diagram_alone_bounds_the_paper_robots_step_end_drift():
    """At the defaults (RK3, accuracy 1e-6) the step-end drift with the drift correction is below
    1e-8 (measured 6.2e-9, what the monitor's projection used to leave before it projected);
    Baumgarte's term alone (velocity_projection: false) leaves 2.5e-8."""
    corrected = _drift_without_the_monitor("{}")
    baumgarte_only = _drift_without_the_monitor("{velocity_projection: false}")
    assert corrected < 1e-8 < baumgarte_only


def test_the_drift_a_step_leaves_is_gone_after_the_next_fixed_step():
    """Fixed steps h: the step after one that ended with drift r holds ρ = γ r / (e^{γh} − 1), which
    takes Aᵀq̇ from r to 0 over h exactly in continuous time; Baumgarte alone keeps e^{−γh} r."""
    h, gamma = 0.01, 20.0
    drift = {}
    for correct in (True, False):
        station = build_closed_loop(load_scenario("paper_5dof", (
            f"{{velocity_projection: {str(correct).lower()}, constraint_stabilization: {gamma}, "
            f"simulator_config: {{use_error_control: false, max_step_size: {h}}}}}")))
        simulator, _ = prepare_simulator(station)
        plant = station.plant
        plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        q = plant.GetPositions(plant_context)
        A = station.plant_model.constraint.constraint_matrix(q)
        plant.SetVelocities(plant_context, plant.GetVelocities(plant_context) + 0.1 * A[:, 0])   # sliding sideways
        simulator.Initialize()
        drift[correct] = []
        for k in range(1, 4):
            simulator.AdvanceTo(k * h)
            drift[correct].append(_step_end_drift(station, simulator))
    # The first step has no previous step length: both only damp it, by e^{−γh}.
    assert drift[True][0] == pytest.approx(0.1 * math.exp(-gamma * h), rel=1e-3)
    assert drift[False][0] == pytest.approx(drift[True][0], rel=1e-9)
    assert drift[False][1] == pytest.approx(0.1 * math.exp(-2 * gamma * h), rel=1e-3)
    # The second removes the first one's drift up to RK3's error in that step (measured 3.5e-4 of
    # it at h = 0.01, falling as h³), the third removes that in turn.
    assert drift[True][1] < 1e-3 * drift[True][0] and drift[True][2] < 1e-6 * drift[True][0]


def test_the_drift_rate_enters_the_constraint_acceleration(paper_robot, plant_and_model, rng):
    """With ρ in its discrete state the plant's forward dynamics under the generalized force give
    Aᵀq̈ + Ȧᵀq̇ = −γ Aᵀq̇ − ρ, off the constraint too (the plant's own dynamics as the oracle)."""
    plant, plant_model = plant_and_model
    gamma = 7.0
    system = ConstraintProjection(plant, plant_model, stabilization=gamma)
    ctx = system.CreateDefaultContext()
    assert ctx.num_discrete_state_groups() == 2   # drift_rate (k), step_starts (2)
    rho = np.array([0.37])
    ctx.SetDiscreteState(0, rho)   # group 0: drift_rate (the class docstring)
    np.testing.assert_array_equal(system.drift_rate(ctx), rho)
    plant_context = plant.CreateDefaultContext()
    for q, eta in random_states(rng, paper_robot, 3):
        qdot = paper_robot.configuration_kinematics(q) @ eta + 0.05 * paper_robot.constraint_matrix(q)[:, 0]
        tau = rng.uniform(-3, 3, 4)
        system.GetInputPort("state").FixValue(ctx, np.concatenate([q, qdot]))
        system.GetInputPort("actuation").FixValue(ctx, tau)
        force = system.GetOutputPort("generalized_force").Eval(ctx)
        plant.SetPositionsAndVelocities(plant_context, np.concatenate([q, qdot]))
        plant.get_applied_generalized_force_input_port().FixValue(plant_context, force)
        vdot = plant.EvalTimeDerivatives(plant_context).CopyToVector()[plant.num_positions():]
        A, Adot = paper_robot.constraint_matrix(q), along(paper_robot.constraint_matrix, q, qdot)
        np.testing.assert_allclose(A.T @ vdot + Adot.T @ qdot, -gamma * A.T @ qdot - rho, atol=1e-8)


def test_an_omnidirectional_base_has_no_drift_state():
    station = build_closed_loop(load_scenario("puma560_omni", "{duration: 0.1}"))
    projection = station.station.GetSubsystemByName("constraint_projection")
    assert projection.CreateDefaultContext().num_discrete_state_groups() == 0


@pytest.mark.parametrize("text", ["{duration: 2.0}", "{duration: 2.0, simulator_config: {accuracy: 1e-3}}"])
def test_the_summarys_max_constraint_residual_is_the_logs(text):
    """Not an upper bound: the summary's figure is the largest step-end |Aᵀq̇| of the per-step log."""
    result = run_scenario(load_scenario("paper_5dof", text))
    logged = float(np.max(np.abs(result.log["constraint_residual"])))
    assert logged > 0 and result.summary["max_constraint_residual"] == logged


def _facts(text="{duration: 0.3}"):
    station = build_closed_loop(load_scenario("paper_5dof", text))
    simulator, monitor = prepare_simulator(station)
    outcome, wall = advance(simulator, station.scenario.duration)
    return gather(station, simulator, monitor, outcome, wall)[0]


def test_summarize_decides_a_failed_write():
    facts = _facts()
    ran = summarize(facts)
    assert ran["status"] == "ok" and ran["reason"] == "" and "files" not in ran
    failed = summarize(facts, Written(("log.npz",), ("overview.png: [Errno 28] No space left on device",)))
    assert failed["status"] == "failed" and "overview.png" in failed["reason"]
    assert failed["files"] == ["log.npz", "summary.json"]
    assert failed["output_errors"] == ["overview.png: [Errno 28] No space left on device"]
    # The run itself finished: its numbers stay, only the status and the reason say what was lost.
    assert failed["final_task_error_norm"] == ran["final_task_error_norm"] and failed["failure_time_s"] is None
    assert summarize(facts, Written(("log.npz",), ()))["status"] == "ok"


def test_a_failed_write_is_in_the_result_and_in_summary_json_alike(tmp_path):
    """A file size limit (a full disk) in this process while the run's files are written: the
    returned summary is the one in summary.json, status failed."""
    scenario = load_scenario("paper_5dof", "{duration: 0.3}")
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (8000, hard))   # Python ignores SIGXFSZ: writes raise EFBIG
    try:
        result = run_scenario(scenario, tmp_path, replay=False)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["status"] == "failed" and "log.npz" in written["reason"]
    assert "log.npz" not in written["files"] and not (tmp_path / "log.npz").exists()
    assert json.loads(json.dumps(result.summary)) == written
