"""Files that are not what they should be (not UTF-8, a directory, a FIFO, too large, unreadable),
alias bombs, and inputs that would never finish are refused in one line within seconds."""

import os
import time

import pytest

from drake_mm.description.types import DescriptionError
from drake_mm.description.paths import bundled_robot_path
from drake_mm.model.loader import load_description
from drake_mm.scenario.config import ScenarioError
from drake_mm.scenario.loading import load_scenario
from drake_mm.io.errors import InputError
from drake_mm.io.yaml_input import MAX_INPUT_BYTES, read_untyped


def _bomb(levels=8, width=10):
    """The 'billion laughs': each anchor a list of `width` aliases of the previous one."""
    parts = ["&a0 [" + ", ".join(["1"] * width) + "]"]
    for i in range(1, levels):
        parts.append(f"&a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "[" + ", ".join(parts) + "]"


def test_an_alias_bomb_in_a_typed_scenario_field_is_refused_at_once(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(f"duration: {_bomb()}\n")
    start = time.perf_counter()
    with pytest.raises(ScenarioError, match=r"expands to 1\.23e\+08 values"):
        load_scenario(path)
    assert time.perf_counter() - start < 2.0


def test_an_alias_bomb_in_a_description_or_in_scenario_text_is_refused():
    text = bundled_robot_path("paper_5dof").read_text() + f"\nlength_unit: {_bomb()}\n"
    with pytest.raises(DescriptionError, match="anchors and aliases"):
        load_description(text=text, source="bomb")
    with pytest.raises(ScenarioError, match="--scenario_text: expands to"):
        load_scenario("paper_5dof", f"{{initial_positions: {_bomb()}}}")


def test_aliases_of_a_reasonable_size_still_work():
    data = read_untyped("a: &g [4, 4, 4]\nb: *g\n", "x")
    assert data == {"a": [4, 4, 4], "b": [4, 4, 4]}


@pytest.mark.parametrize("make, problem", [
    (lambda p: p.write_bytes("robot: paper_5dof\nduration: 2.0  # café\n".encode("latin-1")),
     "is not UTF-8 text (byte 0xe9"),
    (lambda p: p.mkdir(), "is a directory; expected a scenario .yaml"),
    (lambda p: os.mkfifo(p), "is not a regular file (a FIFO"),
    (lambda p: p.write_text("robot: paper_5dof\n" + "# padding\n" * (MAX_INPUT_BYTES // 10)), "expected a scenario "
     f".yaml of at most {MAX_INPUT_BYTES // 1024} kB"),
])
def test_odd_scenario_files_are_refused_in_one_line(tmp_path, make, problem):
    path = tmp_path / "odd.yaml"
    make(path)
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert problem in str(info.value) and str(path) in str(info.value)
    assert time.perf_counter() - start < 2.0


def test_odd_robot_files_are_refused_in_one_line(tmp_path):
    (tmp_path / "robot.yaml").write_bytes(bundled_robot_path("paper_5dof").read_bytes() + "# ñ\n".encode("latin-1"))
    with pytest.raises(DescriptionError, match="is not UTF-8 text"):
        load_description(tmp_path / "robot.yaml")
    os.mkfifo(tmp_path / "fifo.yaml")
    with pytest.raises(InputError, match="FIFO"):   # a read would block forever
        load_scenario("paper_5dof", f"{{robot: {tmp_path / 'fifo.yaml'}}}")


def test_a_file_whose_read_fails_is_refused_in_one_line():
    # /proc/self/mem is a regular file whose read at offset 0 fails (EIO), for root too.
    with pytest.raises(ScenarioError, match="/proc/self/mem: cannot be read .Input/output error"):
        load_scenario("/proc/self/mem")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a chmod 000 file (the EIO case above covers the path)")
def test_an_unreadable_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "secret.yaml"
    path.write_text("robot: paper_5dof\n")
    path.chmod(0)
    with pytest.raises(ScenarioError, match="cannot be read .Permission denied"):
        load_scenario(path)


@pytest.mark.parametrize("text, field", [("{duration: 1e12}", "duration"),
                                         ("{simulator_config: {max_step_size: 1e-12}}", "simulator_config.max_step_size"),
                                         ("{duration: 100.0, log_period: 1e-6}", "log_period")])
def test_runs_that_cannot_finish_are_refused(text, field):
    with pytest.raises(ScenarioError, match=f"--scenario_text: {field}: .*expected at most 1e\\+07"):
        load_scenario("paper_5dof", text)


def test_cli_prints_one_line_for_a_latin1_scenario(tmp_path, capsys):
    # In this process: tests/test_cli_simulate.py runs a one-line error in a fresh `python -m drake_mm.cli`.
    from drake_mm.cli.app import main
    path = tmp_path / "latin1.yaml"
    path.write_bytes("robot: paper_5dof  # é\n".encode("latin-1"))
    code = main(["simulate", str(path), "--out", str(tmp_path / "out"), "--no-meshcat"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "UTF-8" in err
