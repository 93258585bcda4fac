"""Scenario files: loading, Drake-style overrides, and malformed input named by field."""

import pytest

from drake_mm.scenario import ScenarioError, load_scenario


def test_bundled_paper_scenario():
    s = load_scenario("paper_5dof")
    assert s.robot == "paper_5dof" and s.formulation == "projection"
    assert s.reference.kind == "line" and s.reference.goal == [1.2, 0.6, 1.2]
    assert s.controller.K0 == [16.0, 16.0, 16.0]


def test_scenario_text_overrides_fields_and_keeps_the_rest():
    s = load_scenario("paper_5dof", "{duration: 2.5, reference: {duration: 1.0}, controller: {K1: [6, 6, 6]}, "
                                    "simulator_config: {integration_scheme: runge_kutta5}}")
    assert s.duration == 2.5
    assert s.reference.duration == 1.0 and s.reference.goal == [1.2, 0.6, 1.2]
    assert s.controller.K1 == [6.0, 6.0, 6.0] and s.controller.K0 == [16.0, 16.0, 16.0]
    assert s.simulator_config.integration_scheme == "runge_kutta5"


def test_loader_does_not_mutate_defaults():
    a = load_scenario("paper_5dof", "{controller: {K0: [1, 1, 1]}}")
    b = load_scenario("paper_5dof")
    assert a.controller.K0 == [1.0, 1.0, 1.0] and b.controller.K0 == [16.0, 16.0, 16.0]


BAD = [
    ("{initial_positions: [0, 0, 0]}", "initial_positions", "expected 5 values"),
    ("{initial_velocities: [0, 0, 0, .nan]}", "initial_velocities[3]", "finite"),
    ("{formulation: lagrange}", "formulation", "expected one of"),
    ("{duration: -1}", "duration", "positive"),
    ("{reference: {kind: spiral}}", "reference.kind", "expected one of"),
    ("{reference: {goal: [1, 2]}}", "reference.goal", "expected 3 values"),
    ("{controller: {K0: [16, 0, 16]}}", "controller.K0[1]", "positive"),
    ("{controller: {null_space: {objective: beauty}}}", "controller.null_space.objective", "expected one of"),
    ("{controller: {gains: 3}}", "controller.gains", "unknown field"),
    ("{durration: 3}", "durration", "unknown field"),
    ("{log_period: fast}", "log_period", "expected a number"),
    ("{robot: nowhere.yaml}", "robot", "does not exist"),
]


@pytest.mark.parametrize("text,field,words", BAD, ids=[b[1] for b in BAD])
def test_malformed_scenario_names_the_field(text, field, words):
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_5dof", text)
    message = str(info.value)
    assert message.startswith(f"--scenario_text: {field}"), message
    assert words in message, message
    assert isinstance(info.value, ScenarioError)


def test_missing_scenario_file():
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario("no/such/scenario.yaml")


def test_error_in_the_file_names_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("robot: paper_5dof\nduration: 0\n")
    with pytest.raises(ScenarioError, match=f"^{path}: duration: expected a positive number"):
        load_scenario(path)


def test_robot_path_is_relative_to_the_scenario_file(tmp_path):
    from drake_mm.description import bundled_robot_path
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "mine.yaml").write_text(bundled_robot_path("paper_5dof").read_text())
    (tmp_path / "run.yaml").write_text("robot: robots/mine.yaml\nreference: {goal: [1, 0, 0]}\n")
    s = load_scenario(tmp_path / "run.yaml")
    assert s.robot == str(tmp_path / "robots" / "mine.yaml")
