"""Scenario files: loading, Drake-style overrides, and malformed input named by field."""

import re
import warnings
from pathlib import Path

import pytest
import yaml
from conftest import scenario_error, written
from pydrake.common.yaml import yaml_dump_typed

from drake_mm.scenario.config import Scenario, ScenarioError, ScenarioWarning
from drake_mm.scenario.loading import load_scenario


def _deep_update(base: dict, changes: dict) -> dict:
    for key, value in changes.items():
        base[key] = _deep_update(base.get(key) or {}, value) if isinstance(value, dict) else value
    return base


def test_bundled_paper_scenario_is_its_file_over_the_defaults():
    """Every field of the loaded scenario, read back through Drake's serializer, is the file's
    value (the file read here with PyYAML) where the file sets it and the default elsewhere."""
    file_data = yaml.safe_load((Path(__file__).parents[1] / "diagrams" / "paper_5dof.yaml").read_text())
    expected = _deep_update(yaml.safe_load(yaml_dump_typed(Scenario())), file_data)
    loaded = yaml.safe_load(yaml_dump_typed(load_scenario("paper_5dof")))
    loaded.pop("source"), loaded.pop("reach_source")   # where it came from, not YAML fields
    assert loaded == expected


def test_scenario_text_overrides_fields_and_keeps_the_rest():
    s = load_scenario("paper_5dof", "{duration: 2.5, reference: {duration: 1.0}, controller: {K1: [6, 6, 6]}, "
                                    "simulator_config: {integration_scheme: runge_kutta5}}")
    assert s.duration == 2.5
    assert s.reference.duration == 1.0 and s.reference.goal == [1.2, 0.6, 1.2]
    assert s.controller.K1 == [6.0, 6.0, 6.0] and s.controller.K0 == [16.0, 16.0, 16.0]
    assert s.simulator_config.integration_scheme == "runge_kutta5"


def _without_controller(scenario_file: str) -> str:
    """A bundled scenario's text without its `controller:` block (its gains: the defaults)."""
    lines = (Path(__file__).parents[1] / "diagrams" / scenario_file).read_text().splitlines()
    start = lines.index("controller:")
    end = next(i for i in range(start + 1, len(lines)) if not lines[i].startswith(" "))
    return "\n".join(lines[:start] + lines[end:]) + "\n"


def test_a_pose_task_scenario_without_controller_runs_with_default_gains_of_its_size(tmp_path):
    """Every field is optional: the default gains are one number, 16 and 8 for each of the 6 rows."""
    from drake_mm.sim.run import run_scenario
    s = load_scenario(written(tmp_path / "pose.yaml", _without_controller("puma560_omni.yaml")), "{duration: 0.05}")
    assert s.controller.K0 == 16.0 and s.controller.K1 == 8.0
    assert run_scenario(s).summary["status"] == "ok"


def test_the_fix_a_gain_size_error_suggests_works():
    e = scenario_error("puma560_omni", "{controller: {K0: [16, 16, 16]}}")
    assert e.field == "controller.K0" and "has 3 values; expected 6 values" in e.problem, str(e)
    suggested = e.problem.split("(e.g. ")[1].split(")")[0]   # "K0: 16"
    assert load_scenario("puma560_omni", f"{{controller: {{{suggested}}}}}").controller.K0 == 16.0


@pytest.mark.parametrize("gains", ["{K0: 9, K1: 6}", "{K0: 9.0, K1: [6, 6, 6]}"])
def test_a_scalar_gain_is_that_value_for_every_task_coordinate(tmp_path, gains):
    from drake_mm.scenario.controller_config import per_coordinate
    from drake_mm.station.closed_loop import build_closed_loop
    in_file = written(tmp_path / "s.yaml", f"robot: paper_5dof\nreference: {{goal: [1, 0, 0]}}\ncontroller: {gains}\n")
    for s in (load_scenario("paper_5dof", f"{{controller: {gains}}}"), load_scenario(in_file)):
        assert per_coordinate(s.controller.K0, 3).tolist() == [9.0] * 3
        assert per_coordinate(s.controller.K1, 3).tolist() == [6.0] * 3
    build_closed_loop(s)   # the RAC takes them as they are


def test_merging_text_gives_a_new_scenario_and_keeps_the_one_given(tmp_path):
    from drake_mm.scenario.loading import merge_scenario_text
    base = load_scenario("paper_5dof")
    before = yaml_dump_typed(base)
    merged = merge_scenario_text(base, "{controller: {K0: [1, 2, 3]}, duration: 2}")
    assert yaml_dump_typed(base) == before and merged.controller is not base.controller
    assert merged.source == base.source == str(Path(__file__).parents[1] / "diagrams" / "paper_5dof.yaml")
    with pytest.raises(ScenarioError, match="^a sweep run: duration: "):
        merge_scenario_text(base, "{duration: -1}", "a sweep run")
    assert merge_scenario_text(base, "").controller is not base.controller   # an empty text: still a copy


def test_an_error_the_file_introduced_names_the_file_even_with_text(tmp_path):
    path = written(tmp_path / "bad.yaml", "robot: paper_5dof\nreference: {goal: [1, 0, 0]}\ncontroller: {K0: [16, 0, 16]}\n")
    with pytest.raises(ScenarioError, match=f"^{path}: controller.K0.1.: "):
        load_scenario(path, "{duration: 2}")
    with pytest.raises(ScenarioError, match="^--scenario_text: duration: "):
        load_scenario("paper_5dof", "{duration: -2}")


def test_text_that_completes_the_file_is_what_counts(tmp_path):
    """Only the merged scenario runs, so only it must be valid (a file of 3 gains, a 6-D robot given as text)."""
    path = written(tmp_path / "gains.yaml", "robot: paper_5dof\nreference: {goal: [1, 0, 0]}\n"
                                            "controller: {K0: [16, 16, 16]}\n")
    s = load_scenario(path, "{robot: puma560_omni, controller: {K0: 16}, "
                            "reference: {goal: [1.4, 0.3, 0.75, 0.3, -0.4, 0.5]}}")
    assert s.robot == "puma560_omni" and s.controller.K0 == 16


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
    ("{controller: {K0: 0}}", "controller.K0", "positive"),
    ("{controller: {K1: fast}}", "controller.K1", "expected a number or a list of numbers"),
    ("{controller: {K0: [16, 16]}}", "controller.K0", "or one number for all (e.g. K0: 16)"),
    ("{controller: {null_space: {objective: beauty}}}", "controller.null_space.objective", "expected one of"),
    ("{controller: {gains: 3}}", "controller.gains", "unknown field"),
    ("{durration: 3}", "durration", "unknown field"),
    ("{log_period: fast}", "log_period", "expected a number"),
    ("{robot: nowhere.yaml}", "robot", "does not exist"),
    # added with "validation with clear errors"
    ("{controller: {K1: [8, -1, 8]}}", "controller.K1[1]", "Hurwitz"),
    ("{controller: {K0: [16, 16]}}", "controller.K0", "expected 3 values"),
    ("{simulator_config: {integration_scheme: runge_kutta7}}", "simulator_config.integration_scheme",
     "expected one of ['bogacki_shampine3'"),
    ("{simulator_config: {accuracy: 0}}", "simulator_config.accuracy", "expected a positive number"),
    ("{simulator_config: {max_step_size: -0.1}}", "simulator_config.max_step_size", "expected a positive number"),
    ("{simulator_config: {start_time: .inf}}", "simulator_config.start_time", "expected a finite number"),
    ("{simulator_config: {start_time: 20}}", "simulator_config.start_time", "expected less than duration"),
    ("{simulator_config: {target_realtime_rate: -1}}", "simulator_config.target_realtime_rate", "non-negative"),
    ("{simulator_config: {accuracy: fine}}", "simulator_config.accuracy", "expected a number"),
    ("{simulator_config: {use_error_control: 1}}", "simulator_config.use_error_control", "expected true or false"),
    ("{simulator_config: {integrator: rk5}}", "simulator_config.integrator", "unknown field"),
    ("{min_step_size: 0.5}", "min_step_size", "expected at most simulator_config.max_step_size"),
    ("{min_step_size: -1.0e-8}", "min_step_size", "non-negative"),
    ("{log_period: 1.0e-300}", "log_period", "expected 0 (log every step) or at least 1e-06 s"),
    ("{constraint_stabilization: .nan}", "constraint_stabilization", "finite"),
    ("{reference: {start_time: -1}}", "reference.start_time", "non-negative"),
    ("{reference: {duration: 1.0e-60}}", "reference.duration", "at least 1e-06 s"),
    ("{reference: {start_time: 1.0e+20, duration: 1}}", "reference.duration", "leaves a segment of 0 s"),
    ("{reference: {kind: waypoints, points: [[1, 0, 0], [2, 0, 0]], durations: [1]}}", "reference.durations",
     "expected 2 values"),
    ("{reference: {kind: waypoints, points: [[1, 0, 0]], durations: [0]}}", "reference.durations[0]", "positive"),
    ("{reference: {kind: waypoints, points: [[1, 0, 0]], durations: [1], interpolation: cubic}}",
     "reference.interpolation", "expected one of ['line', 'quintic']"),
    ("{reference: {kind: waypoints}}", "reference.points", "missing"),
    ("{controller: {null_space: {gain: -1}}}", "controller.null_space.gain", "non-negative"),
    ("{controller: {null_space: {damping: .inf}}}", "controller.null_space.damping", "finite"),
    ("{controller: {null_space: {preferred_arm_positions: [0.1]}}}",
     "controller.null_space.preferred_arm_positions", "expected 2 values"),
    ("{controller: {damped_least_squares: {threshold: -0.1}}}", "controller.damped_least_squares.threshold",
     "non-negative"),
    ("{duration: 3, duration: 4}", "duration", "given twice"),
    ("{source: elsewhere}", "source", "unknown field"),
    ("{reference: !Rpy {goal: [1, 0, 0]}}", "reference", "unexpected tag !Rpy"),
    ('{controller: {K0: [16, 16, 16]}, "bad\\nkey": 1}', "'bad\\nkey'", "unknown field"),
]


@pytest.mark.parametrize("text,field,words", BAD, ids=[b[1] for b in BAD])
def test_malformed_scenario_names_the_field(text, field, words):
    error = scenario_error("paper_5dof", text)
    message = str(error)
    assert message.startswith(f"--scenario_text: {field}"), message
    assert words in message, message
    assert isinstance(error, ScenarioError)


def test_missing_scenario_file():
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario("no/such/scenario.yaml")


def test_error_in_the_file_names_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("robot: paper_5dof\nduration: 0\n")
    with pytest.raises(ScenarioError, match=f"^{path}: duration: is 0.0; expected a positive number"):
        load_scenario(path)


def test_robot_path_is_relative_to_the_scenario_file(tmp_path):
    from drake_mm.description.paths import bundled_robot_path
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "mine.yaml").write_text(bundled_robot_path("paper_5dof").read_text())
    (tmp_path / "run.yaml").write_text("robot: robots/mine.yaml\nreference: {goal: [1, 0, 0]}\n")
    s = load_scenario(tmp_path / "run.yaml")
    assert s.robot == str(tmp_path / "robots" / "mine.yaml")


def test_yaml_1_2_exponents_are_numbers():
    s = load_scenario("paper_5dof", "{min_step_size: 1e-9, simulator_config: {accuracy: 1e-6}}")
    assert s.min_step_size == 1e-9 and s.simulator_config.accuracy == 1e-6


def test_every_integration_scheme_drake_knows_is_accepted():
    from pydrake.systems.analysis import GetIntegrationSchemes
    for scheme in GetIntegrationSchemes():
        assert load_scenario("paper_5dof", f"{{simulator_config: {{integration_scheme: {scheme}}}}}"
                             ).simulator_config.integration_scheme == scheme


def test_messages_are_one_line_with_an_expected_value():
    for text, field, _ in BAD:
        message = str(scenario_error("paper_5dof", text))
        assert "\n" not in message and "; expected" in message, message


def _warnings_of(*args):
    """The ScenarioWarnings that loading a scenario and building its station give (the reach warning
    needs the station's Robot), and that loading alone gives none."""
    from drake_mm.station.closed_loop import build_closed_loop
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioWarning)
        scenario = load_scenario(*args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build_closed_loop(scenario)
    return [str(w.message) for w in caught if issubclass(w.category, ScenarioWarning)]


@pytest.mark.parametrize("text,field", [
    ("{reference: {goal: [100, 0, 0], duration: 5}}", "reference.goal"),
    ("{reference: {kind: waypoints, points: [[0.5, 0, 0], [90, 0, 0]], durations: [2, 3]}}", "reference.points[1]"),
])
def test_a_goal_out_of_reach_in_time_is_a_warning_naming_the_field(text, field):
    [message] = _warnings_of("paper_5dof", text)
    assert re.match(f"^--scenario_text: {re.escape(field)}: is .* m from the (start|previous waypoint) in x-y.*"
                    "2 m/s.*expected at most", message), message


def test_the_reach_warning_names_the_pass_that_set_the_goal(tmp_path):
    far = written(tmp_path / "far.yaml", "robot: paper_5dof\nreference: {goal: [100, 0, 0], duration: 5}\n")
    [message] = _warnings_of(far, "{duration: 2}")   # the text sets no goal: the file is named
    assert message.startswith(f"{far}: reference.goal: "), message
    [message] = _warnings_of(None, "{reference: {goal: [100, 0, 0], duration: 5}}")   # no file
    assert message.startswith("--scenario_text: reference.goal: "), message


def test_a_reachable_goal_gives_no_warning():
    assert _warnings_of("paper_5dof") == []
    assert _warnings_of("paper_5dof", "{reference: {goal: [10, 0, 0], duration: 5}}") == []   # 2 m/s x 5 s + the arm


def test_a_position_goal_above_the_arm_is_a_warning(tmp_path):
    from drake_mm.description.paths import bundled_robot_path
    robot = tmp_path / "robot.yaml"
    robot.write_text(bundled_robot_path("paper_5dof").read_text().replace("kind: planar_posture", "kind: position"))
    text = f"{{robot: {robot}, reference: {{goal: [1.0, 0.5, 0.237]}}}}"
    assert _warnings_of("paper_5dof", text) == []   # the arm's plane: reachable
    [message] = _warnings_of("paper_5dof", text.replace("0.237]", "2.0]"))
    assert "reference.goal: z = 2 m is out of the arm's reach; expected z within 0.237 ± 0.318 m" in message, message


def test_cli_bad_scenario_file_exits_2_with_one_line_naming_file_and_field(tmp_path, capsys):
    # In this process: tests/test_cli_simulate.py runs a one-line error in a fresh `python -m drake_mm.cli`.
    from drake_mm.cli.app import main
    path = written(tmp_path / "bad.yaml",
                   "robot: paper_5dof\nreference: {goal: [1, 0, 0]}\ncontroller:\n  K0: [16, 0, 16]\n")
    out = tmp_path / "out"
    code = main(["simulate", str(path), "--no-meshcat", "--no-replay", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert f"{path}: controller.K0[1]: is 0.0; expected a positive number" in lines[0]
    assert "Hurwitz" in lines[0]
    assert not out.exists()
