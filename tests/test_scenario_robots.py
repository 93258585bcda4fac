"""A scenario's robots (`robot` and `model_mismatch.robot`) are looked up one way: a bad name
is named by the scenario's field, a problem inside a robot file by that file and its field."""

import json

import pytest

from drake_mm.description.paths import bundled_robot_path
from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario


@pytest.fixture
def broken_robot(tmp_path):
    path = tmp_path / "broken.yaml"
    text = bundled_robot_path("paper_5dof").read_text()
    assert "mass: 9.0" in text
    path.write_text(text.replace("mass: 9.0", "mass: -9.0", 1))
    return path


@pytest.mark.parametrize("field", ["robot", "model_mismatch.robot"])
def test_a_robot_that_is_nowhere_is_named_by_the_scenario_field(field):
    scenario = {"robot": "no_such_robot"} if field == "robot" else {"model_mismatch": {"robot": "no_such_robot"}}
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_5dof", json.dumps(scenario))
    assert info.value.source == "--scenario_text" and info.value.field == field, str(info.value)
    assert info.value.problem.startswith("'no_such_robot' "), str(info.value)


@pytest.mark.parametrize("field", ["robot", "model_mismatch.robot"])
def test_a_problem_inside_a_robot_file_names_that_file_and_its_field(broken_robot, field):
    scenario = ({"robot": str(broken_robot)} if field == "robot"
                else {"model_mismatch": {"robot": str(broken_robot)}})
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_5dof", json.dumps(scenario))
    assert info.value.source == str(broken_robot), str(info.value)
    assert "mass" in info.value.field and "positive" in info.value.problem, str(info.value)
