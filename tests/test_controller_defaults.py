"""The default gains as the closed loop sees them, one check of a task hierarchy (used by the scenario
loader and from code). The layers' imports: tests/test_architecture.py."""

import json

import numpy as np
import pytest

from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario
from drake_mm.scenario.controller_config import ControllerConfig, PriorityTask, per_coordinate
from drake_mm.scenario.controller_defaults import DEFAULT_K0, DEFAULT_K1, default_gains
from drake_mm.io.errors import InputError
from drake_mm.scenario.validation import check_priority_tasks
from drake_mm.systems.task_hierarchy import task_gains


def test_a_scenario_without_gains_closes_the_loop_critically_damped(paper_robot):
    """No `controller` in the scenario: the RAC runs with K0 = 16, K1 = 8, so a setpoint off the
    start pose, from rest, is met along the solution of ë + 8 ė + 16 e = 0 with ė(0) = 0:
    e(t) = e0 (1 + 4t) e^{−4t} (the double pole at −4), row by row."""
    q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.6])
    r0 = paper_robot.task_pose(q0)
    goal = (r0 + np.array([0.15, -0.1, 0.3])).tolist()
    scenario = load_scenario(None, json.dumps({
        "robot": "paper_5dof", "initial_positions": q0.tolist(), "duration": 2.0, "log_period": 0.05,
        "formulation": "reduced", "simulator_config": {"accuracy": 1e-10},
        "reference": {"start": goal, "goal": goal, "duration": 1.0}}))
    log = run_scenario(scenario).log
    t = log["t"]
    e0 = np.array(goal) - r0
    np.testing.assert_allclose(log["task_error"], np.outer((1 + 4 * t) * np.exp(-4 * t), e0), atol=1e-6)
    assert np.max(np.abs(log["task_error"][-1])) < 1e-2 * np.max(np.abs(e0))   # it did converge


def test_the_default_gains_fit_a_six_row_pose_task():
    """default_gains(p) gives one gain per task row, and leaving the gains out gives one number for
    every row (ControllerConfig's default), so a pose robot (p = 6) takes either."""
    base = {"robot": "puma560_omni", "reference": {"goal": [0.5] * 6}}
    scenario = load_scenario(None, json.dumps({**base, "controller": default_gains(6)}))
    assert scenario.controller.K0 == [16.0] * 6 and scenario.controller.K1 == [8.0] * 6
    scenario = load_scenario(None, json.dumps(base))
    assert scenario.controller.K0 == DEFAULT_K0 and scenario.controller.K1 == DEFAULT_K1
    with pytest.raises(ScenarioError, match="controller.K0: has 3 values; expected 6"):
        load_scenario(None, json.dumps({**base, "controller": default_gains(3)}))


def test_the_default_config_is_the_critically_damped_pair_for_every_task_size():
    # s² + K1 s + K0 has a double root exactly when K1² = 4 K0.
    assert DEFAULT_K1 ** 2 == 4 * DEFAULT_K0 and DEFAULT_K0 > 0
    config = ControllerConfig()   # one number for all coordinates
    for size in (3, 6):
        assert {"K0": per_coordinate(config.K0, size).tolist(),
                "K1": per_coordinate(config.K1, size).tolist()} == default_gains(size)


def test_task_gains_default_per_index_and_keep_given_ones():
    K0, K1 = task_gains(PriorityTask("a", [0, 2]))
    assert K0.tolist() == [DEFAULT_K0] * 2 and K1.tolist() == [DEFAULT_K1] * 2
    K0, K1 = task_gains(PriorityTask("a", [0, 2], K0=[1.0, 2.0], K1=[3.0, 4.0]))
    assert K0.tolist() == [1.0, 2.0] and K1.tolist() == [3.0, 4.0]
    K0, K1 = task_gains(PriorityTask("a", [0, 2], K0=4, K1=4.0))   # a number: that value for each index
    assert K0.tolist() == [4.0, 4.0] and K1.tolist() == [4.0, 4.0]


@pytest.mark.parametrize("tasks,field,words", [
    ([PriorityTask("a", [0]), PriorityTask("a", [1])], "tasks[1].name", "unique"),
    ([PriorityTask("", [0])], "tasks[0].name", "non-empty"),
    ([PriorityTask("a", [0], source="joint")], "tasks[0].source", "expected one of ['task', 'configuration']"),
    ([PriorityTask("a", [])], "tasks[0].indices", "0..2"),
    ([PriorityTask("a", [0, 0])], "tasks[0].indices", "distinct"),
    ([PriorityTask("a", [3])], "tasks[0].indices", "rows of the task vector r in 0..2"),
    ([PriorityTask("a", [-1], source="configuration")], "tasks[0].indices", "coordinates of q in 0..4"),
    ([PriorityTask("a", [5], source="configuration")], "tasks[0].indices", "0..4"),
    ([PriorityTask("a", [0, 1], K0=[1.0])], "tasks[0].K0", "expected 2 values"),
    ([PriorityTask("a", [0], K1=[0.0])], "tasks[0].K1[0]", "positive"),
    ([PriorityTask("a", [4], source="configuration", target=[float("nan")])], "tasks[0].target[0]", "finite"),
])
def test_a_bad_hierarchy_is_named_by_field(tasks, field, words):
    with pytest.raises(InputError) as info:
        check_priority_tasks(tasks, n=5, p=3, source="here", field="tasks")
    assert info.value.source == "here" and info.value.field == field and words in info.value.problem, str(info.value)


def test_a_good_hierarchy_passes():
    check_priority_tasks([], n=5, p=3)
    check_priority_tasks([PriorityTask("position", [0, 1], K0=[4.0, 4.0]),
                          PriorityTask("arm", [3, 4], source="configuration", target=[0.1, 0.2])], n=5, p=3)
