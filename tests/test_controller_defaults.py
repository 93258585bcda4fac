"""One definition of the default gains, one check of a task hierarchy (used by the scenario
loader and from code). The layers' imports: tests/test_architecture.py."""

import pytest

from drake_mm.scenario.controller_config import ControllerConfig, PriorityTask, per_coordinate
from drake_mm.scenario.controller_defaults import DEFAULT_K0, DEFAULT_K1, default_gains
from drake_mm.io.errors import InputError
from drake_mm.scenario.validation import check_priority_tasks
from drake_mm.systems.task_hierarchy import task_gains


def test_the_default_gains_are_the_critically_damped_pair():
    # s² + K1 s + K0 has a double root exactly when K1² = 4 K0.
    assert DEFAULT_K1 ** 2 == 4 * DEFAULT_K0 and DEFAULT_K0 > 0
    assert default_gains(6) == {"K0": [DEFAULT_K0] * 6, "K1": [DEFAULT_K1] * 6}
    config = ControllerConfig()   # one number for all coordinates: it fits every task size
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
