"""Numbers no float can hold, in every kind of YAML input, are one line naming the field (exit 2)."""

import subprocess
import sys

import pytest

from drake_mm.description.paths import bundled_robot_path
from drake_mm.description.types import DescriptionError
from drake_mm.io.errors import InputError
from drake_mm.io.yaml_input import read_untyped
from drake_mm.model.loader import load_description
from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.sweep.spec import SweepError, load_sweep

HUGE = "1" + "0" * 400     # an int beyond a float: float() raised OverflowError
HUGER = "1" + "0" * 5000   # beyond Python's 4300 digits of int text: int() raised ValueError


@pytest.mark.parametrize("number", [HUGE, "-" + HUGE, HUGER, "0x" + "f" * 300, "1_" + "0" * 400])
def test_a_huge_integer_in_scenario_text_names_its_field(number):
    with pytest.raises(ScenarioError, match=r"--scenario_text: duration: is an integer of \d+ digits, beyond a "
                                            r"float's range"):
        load_scenario("paper_5dof", f"{{duration: {number}}}")


@pytest.mark.parametrize("text, field", [
    (f"{{simulator_config: {{accuracy: {HUGER}}}}}", "simulator_config.accuracy"),
    (f"{{initial_positions: [0, 0, {HUGE}, 0, 0]}}", r"initial_positions\[2\]"),
    (f"{{reference: {{goal: [{HUGER}, 0, 0]}}}}", r"reference.goal\[0\]"),
])
def test_a_huge_integer_deep_in_a_scenario_names_its_path(text, field):
    with pytest.raises(ScenarioError, match=f"--scenario_text: {field}: is an integer of"):
        load_scenario("paper_5dof", text)


def test_a_huge_integer_in_a_description_file_names_its_field(tmp_path):
    text = bundled_robot_path("paper_5dof").read_text().replace("mass: 9.0", f"mass: {HUGER}", 1)
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(DescriptionError, match=r"robot.yaml: links\[0\].mass: is an integer of 5001 digits"):
        load_description(path)


def test_a_huge_integer_in_a_sweep_file_names_its_field(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(f"scenario: paper_5dof\ngrid:\n  duration: [1.0, {HUGER}]\n")
    with pytest.raises(SweepError, match=r"sweep.yaml: grid.duration\[1\]: is an integer of 5001 digits"):
        load_sweep(path)


def test_numbers_a_float_holds_still_read():
    assert read_untyped("{a: " + "9" * 300 + ", b: 1e308, c: -7}", "x") == {"a": int("9" * 300), "b": 1e308, "c": -7}


def test_a_huge_integer_key_is_refused_too():
    with pytest.raises(InputError, match=r"x: \(top level\): is an integer of 401 digits"):
        read_untyped(f"{{{HUGE}: 1}}", "x")


@pytest.mark.parametrize("number", [HUGE, HUGER])
def test_cli_prints_one_line_and_exits_2_for_a_huge_duration(tmp_path, number):
    result = subprocess.run([sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--out",
                             str(tmp_path / "out"), "--no-replay", "--scenario_text", f"{{duration: {number}}}"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr[-2000:]
    assert result.stderr.count("\n") == 1 and "duration: is an integer of" in result.stderr, result.stderr


def test_a_start_time_far_before_zero_is_blamed_not_the_duration():
    with pytest.raises(ScenarioError, match=r"--scenario_text: simulator_config.start_time: is -1e\+300 s, so the "
                                            r"run needs"):
        load_scenario("paper_5dof", "{simulator_config: {start_time: -1e300}}")


def test_exponent_numbers_are_numbers_in_every_field_kind():
    """YAML 1.2 reads 1e-3 as a number; PyYAML (1.1, inside Drake's Python loader) as text, which a field
    taking a number or a list refused: 'cannot accept a yaml value '1e-3' of type str'."""
    import yaml
    from drake_mm.scenario.loading import load_scenario
    s = load_scenario("paper_5dof", "{controller: {rate: 5e2, noise: {q: 1e-3, eta: [2e-3, 0, 0, 1E-4], seed: 1}}}")
    assert s.controller.noise.q == 1e-3 and s.controller.noise.eta == [2e-3, 0.0, 0.0, 1e-4]
    assert s.controller.rate == 500.0
    assert yaml.safe_load("a: 1e-3") == {"a": "1e-3"}   # PyYAML's own SafeLoader is left as it is
