"""What drake-mm prints (drake_mm/cli/console.py): short notes, Drake's parser warnings summed up per
file, the full text in notes.txt, -q and -v."""

import importlib.util
import logging
import warnings
from pathlib import Path

import pytest
from conftest import run_cli
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from drake_mm.cli.console import NOTE_WIDTH, NORMAL, Console, shorten
from drake_mm.model.arm_file import ParserWarningsNote, add_arm_file

# A URDF arm with what stock files carry and Drake's parser warns about: a joint's <calibration> and
# <safety_controller> (tags Drake does not read), joint friction, a transmission of another type.
NOISY_ARM = """<?xml version="1.0"?>
<robot name="noisy_arm">
  <link name="base"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
    <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link2"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
    <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/><calibration rising="0.0"/>
    <safety_controller k_velocity="10"/><dynamics friction="0.5"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.2 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/>
    <safety_controller k_velocity="10"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/><origin xyz="0.2 0 0"/></joint>
  <transmission name="t1"><type>transmission_interface/CustomTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
</robot>
"""


def _parse(path, text, caplog):
    """The ParserWarningsNotes of parsing `text` (written to `path`) into a new plant; Drake's log in caplog."""
    path.write_text(text)
    plant = MultibodyPlant(time_step=0.0)
    with warnings.catch_warnings(record=True) as caught, caplog.at_level(logging.WARNING, logger="drake"):
        warnings.simplefilter("always")
        add_arm_file(plant, Parser(plant), path)
    return [w.message for w in caught if issubclass(w.category, ParserWarningsNote)]


def test_drakes_parser_warnings_on_ignored_tags_are_one_note_per_file(tmp_path, caplog):
    path = tmp_path / "noisy_arm.urdf"
    notes = _parse(path, NOISY_ARM, caplog)
    assert len(notes) == 1
    note = notes[0]
    assert note.summary == "noisy_arm.urdf: 5 parser warnings (2 safety_controller, 1 calibration, 1 friction, " \
                           "1 transmission)"
    assert len(note.details) == 5 and all(str(path) in line for line in note.details)
    assert not [r for r in caplog.records if r.name == "drake" and "unsupported" in r.getMessage()]  # taken, not logged
    with warnings.catch_warnings(record=True) as again:   # a second plant of the same file: said once
        warnings.simplefilter("always")
        plant = MultibodyPlant(time_step=0.0)
        add_arm_file(plant, Parser(plant), path)
    assert not [w for w in again if issubclass(w.category, ParserWarningsNote)]


def test_a_long_note_becomes_one_short_line():
    text = ("/home/u/robots/tiago.yaml: link(s) without visuals (base_footprint, base_imu_link, xtion_link, "
            "xtion_optical_frame, arm_7_link) are drawn as stand-ins (the base and short links as their inertia "
            "box, the others as a capsule between their joints); give them `visuals` to draw them yourself")
    line = shorten(text, NOTE_WIDTH - len("drake-mm: "))
    assert line == "tiago.yaml: link(s) without visuals (5: base_footprint, …) are drawn as stand-ins"
    assert shorten("short; and more", 90) == "short"
    assert len(shorten("word " * 60, 40)) <= 40


def test_notes_go_whole_to_notes_txt_and_short_to_the_terminal(tmp_path, capsys):
    console = Console(NORMAL)
    full = "tiago.yaml: " + "a long sentence about what was changed, " * 6
    with console.capture():
        note = ParserWarningsNote(Path("/x/arm.urdf"), ["<literal-string>.urdf:3: warning: The tag 'calibration' "
                                                        "found as a child of 'joint' is currently unsupported"])
        warnings.warn(note)
        from drake_mm.description.types import ArmFileNote
        warnings.warn(full, ArmFileNote)
        warnings.warn("a goal far out of reach", UserWarning)   # not a note: said whole
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "drake-mm: arm.urdf: 1 parser warnings (1 calibration)"
    assert len(err[1]) <= NOTE_WIDTH and err[1].endswith("…")
    assert err[2] == "drake-mm: warning: a goal far out of reach"
    text = console.write_notes(tmp_path).read_text()
    assert "/x/arm.urdf (as prepared by drake_mm):3: warning: The tag 'calibration'" in text
    assert full.strip() in text and "a goal far out of reach" in text
    assert not list(tmp_path.glob(".*.tmp"))   # written atomically: no temporary file left
    assert Console(NORMAL).write_notes(tmp_path) is None and not (tmp_path / "notes.txt").exists()   # none: removed


@pytest.fixture(scope="module")
def noisy_robot(tmp_path_factory):
    """paper_5dof_urdf_arm with its arm file carrying the tags of NOISY_ARM (2 <safety_controller>, a
    <calibration>, joint friction, a non-simple transmission)."""
    from drake_mm.io.resources import models_dir
    root = tmp_path_factory.mktemp("noisy")
    urdf = (models_dir() / "paper_arm_2link.urdf").read_text()
    for joint in ("theta4", "theta5"):
        start = f'<joint name="{joint}" type="continuous">'
        assert start in urdf
        extra = '<calibration rising="0.0"/><dynamics friction="0.5"/>' if joint == "theta4" else ""
        urdf = urdf.replace(start, f'{start}<safety_controller k_velocity="10"/>{extra}')
    transmission = NOISY_ARM[NOISY_ARM.index("<transmission"):NOISY_ARM.index("</robot>")].replace("j1", "theta4")
    (root / "noisy_arm.urdf").write_text(urdf.replace("</robot>", transmission + "</robot>"))
    text = (models_dir() / "paper_5dof_urdf_arm.yaml").read_text()
    assert "package://drake_mm/paper_arm_2link.urdf" in text
    robot = root / "noisy.yaml"
    robot.write_text(text.replace("package://drake_mm/paper_arm_2link.urdf", str(root / "noisy_arm.urdf")))
    return robot


def _simulate(robot, out, *flags):
    return run_cli("simulate", str(robot), "--out", str(out), "--no-replay", *flags, "--scenario_text",
                   "{reference: {goal: [0.5, 0.2, 0.3], duration: 0.2}, duration: 0.2}")


def test_quiet_prints_nothing_but_still_writes_the_notes(noisy_robot, tmp_path):
    result = _simulate(noisy_robot, tmp_path / "q", "-q")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    assert "safety_controller" in (tmp_path / "q" / "notes.txt").read_text()


def test_default_sums_up_and_verbose_shows_every_parser_warning(noisy_robot, tmp_path):
    default = _simulate(noisy_robot, tmp_path / "d")
    verbose = _simulate(noisy_robot, tmp_path / "v", "--verbose")
    assert default.returncode == 0 and verbose.returncode == 0, default.stderr + verbose.stderr
    assert "noisy_arm.urdf: 5 parser warnings" in default.stderr and "WARNING:drake" not in default.stderr
    assert default.stderr.count("safety_controller") == 1   # in the summary only
    assert verbose.stderr.count("The tag 'safety_controller' found as a child of 'joint'") == 2   # each one
    assert len(verbose.stderr.splitlines()) > len(default.stderr.splitlines())


# What the PR2's URDF adds: an attribute Drake does not read (a link's `type`), a transmission with a
# gear ratio, one on a joint that is fixed.
GEARED_ARM = NOISY_ARM.replace('<link name="tool"/>', '<link name="tool" type="laser"/>').replace(
    "<mechanicalReduction>1</mechanicalReduction>", "<mechanicalReduction>-90.5</mechanicalReduction>").replace(
    "</robot>", """  <transmission name="t2" type="pr2_mechanism_model/SimpleTransmission">
    <actuator name="m2"/><joint name="tool_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
</robot>""")


def test_drakes_warnings_on_link_attributes_and_transmissions_are_in_the_one_note(tmp_path, caplog):
    (note,) = _parse(tmp_path / "geared_arm.urdf", GEARED_ARM, caplog)
    assert "1 type" in note.summary and "transmission" in note.summary, note.summary
    assert not [r for r in caplog.records if r.name == "drake" and r.levelno >= logging.WARNING], \
        [r.getMessage() for r in caplog.records]


@pytest.mark.skipif(importlib.util.find_spec("example_robot_data") is None and not any(
    (Path(p) / "cmeel.prefix" / "share" / "example-robot-data").is_dir() for p in __import__("sys").path if p),
    reason="needs example-robot-data (the stock_arms extra)")
@pytest.mark.parametrize("robot", ["tiago", "pr2"])
def test_a_real_robot_simulates_in_at_most_five_short_lines(tmp_path, robot):
    out = tmp_path / robot
    result = run_cli("simulate", robot, "--out", str(out), "--scenario_text", "{duration: 0.05}", timeout=300)
    assert result.returncode == 0, result.stderr
    # The progress line comes every 2 s of wall time (none on an idle machine for this run): it says
    # the run is alive, it is not noise, and a busy machine must not fail the test.
    lines = [line for line in result.stderr.splitlines() if not line.startswith("  t = ")]
    assert len(lines) <= 5, result.stderr
    assert "WARNING:drake" not in result.stderr
    notes = [line for line in lines if "results in" not in line]   # that one names paths
    assert all(len(line) <= 110 for line in notes), notes
    assert any(f"{robot}.urdf:" in line and "parser warnings" in line for line in notes)
    text = (out / "notes.txt").read_text()
    assert text.count("found as a child of 'joint' is currently unsupported") >= 10   # every one, in full
    assert "joint damping left out" in text


def test_a_command_without_notes_txt_says_how_to_see_the_notes_in_full(noisy_robot):
    result = run_cli("model", str(noisy_robot))
    assert result.returncode == 0, result.stderr
    lines = result.stderr.splitlines()
    assert lines == ["drake-mm: noisy_arm.urdf: 5 parser warnings (2 safety_controller, 1 calibration, 1 friction, "
                     "1 transmission)", "drake-mm: some notes were shortened; -v prints them in full"]
    assert "M[" in result.stdout or "D[" in result.stdout   # the model itself, on stdout
