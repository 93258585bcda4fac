"""Velocity and effort limits from the robot's own file (URDF <limit velocity effort>, SDFormat
<axis><limit><velocity><effort>) in description.actuators, the description's own entries overriding
them, said once."""

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import load_example_robot
from drake_mm.description.types import ArmFileNote, DescriptionError
from drake_mm.io.resources import models_dir
from drake_mm.model.loader import load_description

URDF_ROBOT = models_dir() / "paper_5dof_urdf_arm.yaml"
URDF_TEXT = (models_dir() / "paper_arm_2link.urdf").read_text()
THETA4 = '<joint name="theta4" type="continuous">'
THETA5 = '<joint name="theta5" type="continuous">'
AXIS5 = """    <origin xyz="0.150 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>"""


def _tiago():
    """TIAGo's description, if example-robot-data (its URDF) is installed."""
    return load_example_robot("tiago", "tiago_description").description


def _robot(tmp_path, arm_text, suffix=".urdf", actuators="", **replace):
    """paper_5dof_urdf_arm.yaml in tmp_path with its arm file `arm_text` (η = v, θ3̇, θ4̇, θ5̇)."""
    (tmp_path / f"arm{suffix}").write_text(arm_text)
    text = URDF_ROBOT.read_text().replace("file: package://drake_mm/paper_arm_2link.urdf", f"file: arm{suffix}")
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "robot.yaml"
    path.write_text(text + (f"\nactuators: {actuators}\n" if actuators else ""))
    return path


def _arm(theta4_limit: str = "", theta5_limit: str = "") -> str:
    """The paper's two-link URDF arm with <limit> elements on its (continuous) joints."""
    text = URDF_TEXT
    if theta4_limit:
        text = text.replace(THETA4, THETA4 + f"\n    {theta4_limit}")
    if theta5_limit:
        text = text.replace(AXIS5, AXIS5.replace('<axis xyz="0 0 1"/>', f'<axis xyz="0 0 1"/>\n    {theta5_limit}'))
    return text


def test_tiagos_file_limits_fill_its_arm_actuators():
    """TIAGo's URDF numbers, by joint: the torso's 0.07 m/s and 2000 N, arm_1's 2.7 rad/s and 39 N·m,
    arm_5's 3 N·m (a DifferentialTransmission joint, whose effort Drake's parser drops); the base's
    v and heading rate have none in any file."""
    d = _tiago()
    names = [None, None] + [name for name, _ in d.arm_model.joints]   # η = v, φ̇, then the arm's joints
    velocity = dict(zip(names[2:], d.actuators.velocity_limits[2:]))
    torque = dict(zip(names[2:], d.actuators.torque_limits[2:]))
    assert velocity["torso_lift_joint"] == 0.07 and torque["torso_lift_joint"] == 2000.0
    assert velocity["arm_1_joint"] == 2.7 and torque["arm_1_joint"] == 39.0
    assert velocity["arm_5_joint"] == 1.95 and torque["arm_5_joint"] == 3.0
    assert torque["arm_7_joint"] == 6.6
    assert np.all(np.isinf(d.actuators.velocity_limits[:2])) and np.all(np.isinf(d.actuators.torque_limits[:2]))


def test_a_continuous_joint_keeps_its_velocity_and_effort_limits_and_no_position_limit(tmp_path):
    d = load_description(_robot(tmp_path, _arm('<limit velocity="3" effort="7"/>')))
    assert d.actuators.velocity_limits == [math.inf, math.inf, 3.0, math.inf]
    assert d.actuators.torque_limits == [math.inf, math.inf, 7.0, math.inf]
    lower, upper = d.position_limits()
    assert np.all(np.isinf(lower)) and np.all(np.isinf(upper))


def test_a_urdf_zero_velocity_or_effort_is_no_limit(tmp_path):
    """ROS files write effort="0" velocity="0" where nobody measured them: no limit, not a locked joint."""
    d = load_description(_robot(tmp_path, _arm('<limit velocity="0" effort="0"/>', '<limit velocity="2" effort="0"/>')))
    assert d.actuators.velocity_limits == [math.inf, math.inf, math.inf, 2.0]
    assert d.actuators.torque_limits is None   # no actuator limited at all: today's "no limit"


def test_an_sdformat_negative_limit_is_no_limit(tmp_path):
    """SDFormat's spec: a negative <velocity> or <effort> (its default -1) is not enforced."""
    from tests.test_model_files import SDF_ARM
    text = SDF_ARM.replace("<axis><xyz>0 0 1</xyz></axis></joint>",
                           "<axis><xyz>0 0 1</xyz><limit><velocity>-1</velocity><effort>5</effort></limit></axis>"
                           "</joint>", 1)
    d = load_description(_robot(tmp_path, text, suffix=".sdf", **{"end_effector_frame: end_effector":
                                                                  "end_effector_frame: tip"}))
    assert d.actuators.velocity_limits is None
    assert d.actuators.torque_limits == [math.inf, math.inf, 5.0, math.inf]


def test_the_descriptions_entries_override_the_files_said_once(tmp_path):
    """velocity_limits [1, 2, 4, null], torque_limits [null, null, .inf, null]: v, θ3̇ and θ4̇ as given (θ4̇
    over the file's 3), θ5̇ the file's 2; θ4's torque unlimited over the file's 7; one ArmFileNote line
    naming the overrides, and none when the same file loads again."""
    path = _robot(tmp_path, _arm('<limit velocity="3" effort="7"/>', '<limit velocity="2" effort="5"/>'),
                  actuators="{velocity_limits: [1, 2, 4, null], torque_limits: [null, null, .inf, null]}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = load_description(path)
        again = load_description(path)
    assert d.actuators.velocity_limits == [1.0, 2.0, 4.0, 2.0] == again.actuators.velocity_limits
    assert d.actuators.torque_limits == [math.inf, math.inf, math.inf, 5.0]
    notes = [w.message for w in caught if isinstance(w.message, ArmFileNote) and "override" in str(w.message)]
    assert len(notes) == 1
    assert notes[0].summary == ("robot.yaml: actuators.velocity_limits and actuators.torque_limits override "
                                "arm.urdf's own limits for 2 entries")
    assert notes[0].details == ["velocity limit of theta4 3 -> 4", "effort limit of theta4 7 -> inf"]


def test_the_description_can_limit_what_the_file_leaves_open(tmp_path):
    d = load_description(_robot(tmp_path, _arm(), actuators="{torque_limits: [100, 50, 10, 10]}"))
    assert d.actuators.torque_limits == [100.0, 50.0, 10.0, 10.0] and d.actuators.velocity_limits is None


@pytest.mark.parametrize("limit, words", [
    ('<limit velocity="fast" effort="7"/>', "joint 'theta4' has velocity limit 'fast'; expected a number"),
    ('<limit velocity="3" effort="nan"/>', "joint 'theta4' has effort limit 'nan'; expected a number"),
    ('<limit velocity="-3" effort="7"/>', "joint 'theta4' has velocity limit -3; expected a non-negative number"),
])
def test_a_bad_file_limit_is_one_line_naming_the_joint(tmp_path, limit, words):
    with pytest.raises(DescriptionError, match=re.escape(words)) as caught:
        load_description(_robot(tmp_path, _arm(limit)))
    assert "arm_model.file" in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize("value, words", [
    ("[1, 2, 0, 1]", "actuators.velocity_limits[2]: is 0; expected a positive number (.inf: no limit; null: "
                     "the arm or robot file's)"),
    ("[1, 2, .nan, 1]", "actuators.velocity_limits[2]: is nan; expected a positive number"),
    ("[1, 2, fast, 1]", "actuators.velocity_limits[2]: is 'fast'"),
    ("[1, 2, 3]", "actuators.velocity_limits: has 3 values; expected 4 values"),
])
def test_bad_description_limits_name_the_entry(tmp_path, value, words):
    with pytest.raises(DescriptionError, match=re.escape(words)):
        load_description(_robot(tmp_path, _arm(), actuators=f"{{velocity_limits: {value}}}"))


def test_a_dh_robots_null_or_inf_entries_are_no_limit(tmp_path):
    from drake_mm.description.paths import bundled_robot_path
    path = tmp_path / "paper.yaml"
    path.write_text(bundled_robot_path("paper_5dof").read_text()
                    + "\nactuators: {velocity_limits: [null, .inf, 0.5, null], torque_limits: [null, .inf, null, null]}\n")
    d = load_description(path)
    assert d.actuators.velocity_limits == [math.inf, math.inf, 0.5, math.inf] and d.actuators.torque_limits is None


def test_tiagos_drive_wheel_limits_fill_the_bases_wheel_envelope():
    """The drive wheels' <limit effort="6.0" velocity="10.152284264"/>: the Base's wheel_speed_limit
    (rad/s) and wheel_torque_limit (N·m), the QP's wheel envelope, where Base has those fields."""
    d = _tiago()
    if not hasattr(d.base, "wheel_speed_limit"):
        pytest.skip("this Base has no wheel envelope (wheel_speed_limit, wheel_torque_limit) to fill")
    assert d.base.wheel_speed_limit == 10.152284264 and d.base.wheel_torque_limit == 6.0


# A robot file's numbers: refused in one line as a DH description's are, never a traceback or Drake's silent 1 kg.
LINK1_MASS = '<mass value="0.1"/>'
LINK1_ORIGIN = '<origin xyz="0.075 0 0" rpy="0 0 0"/>'


@pytest.mark.parametrize("old, new, words", [
    (LINK1_ORIGIN, '<origin xyz="nan 0 0" rpy="0 0 0"/>', "link 'link1' has <origin xyz='nan 0 0'>; expected 3 "
     "numbers: a finite length in m"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="inf 0 1"/>', "joint 'theta4' has <axis xyz='inf 0 1'>; expected 3 numbers: "
     "a finite, non-zero axis"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', "joint 'theta4' has <axis xyz='0 0 0'>; expected 3 numbers: a "
     "finite, non-zero axis"),
    (LINK1_MASS, '<mass value="-5"/>', "link 'link1' has <mass value='-5'>; expected one number: a non-negative mass "
     "in kg"),
    (LINK1_MASS, '<mass value="0.1kg"/>', "link 'link1' has <mass value='0.1kg'>; expected one number"),
    (LINK1_MASS, '<mass value="1e9"/>', "link 'link1' has <mass value='1e9'>; expected one number: a non-negative "
     "mass in kg (0: a massless link), at most 1e+06"),
    ('ixx="4.166666666666668e-05"', 'ixx="nan"', "link 'link1' has <inertia ixx='nan'>; expected one number"),
    ('<box size="0.150 0.05 0.05"/>', '<box size="0.150 0.05"/>', "link 'link1' has <box size='0.150 0.05'>; "
     "expected 3 numbers: a non-negative size in m"),
    (LINK1_ORIGIN, '<origin xyz="0.075 0 0" rpy="0 pi 0"/>', "link 'link1' has <origin rpy='0 pi 0'>; expected 3 "
     "numbers: a finite angle in rad"),
])
def test_a_urdf_with_a_non_finite_or_unphysical_number_is_one_line_naming_it(tmp_path, old, new, words):
    assert old in URDF_TEXT
    text = URDF_TEXT.replace(old, new, 1)
    with pytest.raises(DescriptionError, match=re.escape(words)) as caught:
        load_description(_robot(tmp_path, text))
    assert "arm_model.file: 'arm.urdf': " in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize("limit, words", [
    ('<limit lower="1" upper="-1" velocity="1" effort="1"/>', "joint 'theta4' has <limit> lower 1 above upper -1"),
    ('<limit lower="nan" upper="1" velocity="1" effort="1"/>', "joint 'theta4' has <limit lower='nan'>; expected one "
     "number: a number (inf for an open side)"),
])
def test_bad_position_limits_in_a_urdf_are_one_line(tmp_path, limit, words):
    text = _arm(limit).replace('name="theta4" type="continuous"', 'name="theta4" type="revolute"')
    with pytest.raises(DescriptionError, match=re.escape(words)):
        load_description(_robot(tmp_path, text))


@pytest.mark.parametrize("old, new, words", [
    ("<pose>0.150 0 0 0 0 0</pose>", "<pose>0.150 nan 0 0 0 0</pose>", "link 'l2' has <pose>0.150 nan 0 0 0 0</pose>;"
     " expected 6 numbers: a finite pose"),
    ("<mass>0.1</mass>", "<mass>-5</mass>", "link 'l1' has <mass>-5</mass>; expected one number: a non-negative mass"),
    ("<axis><xyz>0 0 1</xyz></axis>", "<axis><xyz>inf 0 1</xyz></axis>", "joint 'theta4' has <xyz>inf 0 1</xyz>"),
])
def test_an_sdformat_file_with_a_bad_number_is_one_line_naming_it(tmp_path, old, new, words):
    from tests.test_model_files import SDF_ARM
    assert old in SDF_ARM
    with pytest.raises(DescriptionError, match=re.escape(words)):
        load_description(_robot(tmp_path, SDF_ARM.replace(old, new, 1), suffix=".sdf",
                                **{"end_effector_frame: end_effector": "end_effector_frame: tip"}))


def test_a_whole_robot_files_bad_mass_is_refused_naming_robot_file(tmp_path):
    """The same check for a robot_file robot (parsed first by robot_file.py): TIAGo's URDF with one mass -5."""
    d = _tiago()
    urdf = Path(d.arm_model.path)
    text = urdf.read_text()
    start = text.index('<link name="arm_1_link">')
    mass = text.index("<mass value=", start)
    end = text.index("/>", mass)
    (tmp_path / "tiago.urdf").write_text(text[:mass] + '<mass value="-5"' + text[end:])
    yaml = (models_dir() / "tiago.yaml").read_text().replace(
        "file: package://example-robot-data/robots/tiago_description/robots/tiago.urdf", "file: tiago.urdf")
    mesh_root = urdf.parents[3]   # example-robot-data's robots/ directory: the meshes' package
    yaml = yaml.replace("  base_link:", f"  packages: [{{name: example-robot-data, path: {mesh_root.parent}}}]\n"
                        "  base_link:")
    (tmp_path / "tiago.yaml").write_text(yaml)
    with pytest.raises(DescriptionError, match=re.escape("robot_file.file: 'tiago.urdf': link 'arm_1_link' has "
                                                         "<mass value='-5'>; expected one number: a non-negative")):
        load_description(tmp_path / "tiago.yaml")
