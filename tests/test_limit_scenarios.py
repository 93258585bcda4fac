"""A run's own position limits (scenario `position_limits`) and the bundled scenarios that show a limit
the analytic controller breaks and the task-space QP holds: the paper robot's θ4, TIAGo reaching low
against its torso; and the sweep over the limit's tightness."""

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import has_example_robot_data

from drake_mm.io.errors import InputError
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.actuator_limits import POSITION_LIMIT_TOLERANCE
from drake_mm.sim.run import run_scenario
from drake_mm.station.station import make_station
from drake_mm.sweep.overrides import override_scenario

INF = math.inf


@pytest.mark.parametrize("text, field, says", [
    ("{position_limits: [[-1, 1]]}", "position_limits", "has 1 pairs; expected 5"),
    ("{position_limits: [[-.inf, .inf], [-.inf, .inf], [-.inf, .inf], [.nan, 1], [-1, 1]]}", "position_limits[3]",
     "no NaN"),
    ("{position_limits: [[-.inf, .inf], [-.inf, .inf], [-.inf, .inf], [1, -1], [-1, 1]]}", "position_limits[3]",
     "lower 1 is above upper -1"),
    ("{position_limits: [[-.inf, .inf], [-.inf, .inf], [-.inf, .inf], [0], [-1, 1]]}", "position_limits[3]",
     "expected [lower, upper]"),
])
def test_bad_position_limits_are_one_line_naming_the_pair(text, field, says):
    with pytest.raises(InputError) as caught:
        load_scenario("paper_5dof", text)
    assert caught.value.field == field and says in str(caught.value) and "\n" not in str(caught.value)


def test_a_runs_position_limits_replace_the_robots_and_leave_the_shared_description_alone():
    scenario = load_scenario("paper_5dof_joint_limit")
    station = make_station(scenario)
    lower, upper = station.controller_robot.description.position_limits()
    assert lower[3] == -0.35 and upper[3] == 0.35 and np.isinf(lower[[0, 1, 2, 4]]).all()
    assert station.robot.description.position_limits()[1][3] == 0.35   # the simulated robot's too
    plain = make_station(load_scenario("paper_5dof"))
    assert np.isinf(plain.controller_robot.description.position_limits()[1]).all()


def test_the_analytic_controller_breaks_the_paper_joint_limit_the_qp_holds_it():
    runs = {kind: run_scenario(load_scenario("paper_5dof_joint_limit", f"{{controller: {{kind: {kind}}}}}"),
                               replay=False) for kind in ("rac", "qp")}
    rac, qp = runs["rac"].summary, runs["qp"].summary
    assert rac["status"] == "limit_exceeded" and "theta4" in rac["reason"]
    assert 0.05 < rac["max_position_limit_violation"] < 0.07   # θ4 reaches 0.408 rad
    assert qp["status"] == "ok" and qp["max_position_limit_violation"] <= POSITION_LIMIT_TOLERANCE
    assert runs["qp"].log["q"][:, 3].max() <= 0.35 + POSITION_LIMIT_TOLERANCE
    for summary in (rac, qp):   # both still track the line: redundancy takes the limited joint's share
        assert summary["final_task_error_norm"] < 1e-6


def test_a_sweep_over_limit_tightness_keeps_the_open_sides_infinite():
    """A sweep hands its override to the scenario as text: JSON would turn ±inf into strings."""
    base = load_scenario("paper_5dof_joint_limit")
    scenario = override_scenario(base, {"position_limits[3]": [-0.3, 0.3]}, "sweep run 0")
    assert scenario.position_limits[3] == [-0.3, 0.3]
    assert scenario.position_limits[0] == [-INF, INF] and scenario.position_limits[4] == [-INF, INF]


@pytest.mark.skipif(not has_example_robot_data("tiago_description"), reason="example-robot-data is not installed (pip install example-robot-data)")
def test_tiago_reaching_low_breaks_its_torso_limit_under_the_analytic_controller_not_the_qp():
    text = "{duration: 5.0, controller: {kind: %s}}"
    rac = run_scenario(load_scenario("tiago_low_reach", text % "rac"), replay=False)
    qp = run_scenario(load_scenario("tiago_low_reach", text % "qp"), replay=False)
    assert rac.summary["status"] == "limit_exceeded" and "torso_lift_joint" in rac.summary["reason"]
    assert rac.log["q"][:, 3].min() < -0.05   # the torso 5+ cm below its lower limit 0
    assert qp.summary["status"] == "ok", qp.summary["reason"]
    assert qp.log["q"][:, 3].min() >= -POSITION_LIMIT_TOLERANCE
    # Tracked all the same: at the reference's end the gripper is on the goal to a millimetre.
    assert qp.summary["final_task_error_norm"] < 1e-3


def test_the_bundled_limit_sweep_gives_a_valid_scenario_for_every_grid_point():
    from drake_mm import sweep
    spec = sweep.load_sweep(Path(__file__).resolve().parents[1] / "diagrams" / "sweep_joint_limit.yaml")
    assert spec.parameters == ["position_limits[3]", "controller.kind"]
    base = load_scenario(spec.scenario, spec.scenario_text)
    for limits in spec.grid["position_limits[3]"]:
        for kind in spec.grid["controller.kind"]:
            scenario = override_scenario(base, {"position_limits[3]": limits, "controller.kind": kind}, "sweep run")
            assert scenario.position_limits[3] == limits and scenario.controller.kind == kind
