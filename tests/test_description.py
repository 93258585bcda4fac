"""Robot description files: the bundled paper robot and every kind of malformed input."""

import math
import re

import pytest

from drake_mm.description.types import DescriptionError
from drake_mm.description.paths import bundled_robot_path
from drake_mm.model.loader import load_description

PAPER = bundled_robot_path("paper_5dof").read_text()


def test_paper_tables_load_in_si_units():
    d = load_description("paper_5dof")
    assert [j.type for j in d.joints] == ["prismatic", "prismatic", "revolute", "revolute", "revolute"]
    assert [j.alpha for j in d.joints] == [-math.pi / 2, math.pi / 2, 0, 0, 0]
    assert [j.theta for j in d.joints] == [0, -math.pi / 2, 0, 0, 0]
    assert [j.a for j in d.joints] == [0, 0, 0, 0.150, 0.168]
    assert [j.d for j in d.joints] == [0, 0, 0.237, 0, 0]
    assert [(l.joint, l.mass, l.box) for l in d.links] == [
        ("theta3", 9.0, [0.445, 0.393, 0.237]), ("theta4", 0.1, [0.150, 0.050, 0.050]),
        ("theta5", 0.1, [0.168, 0.050, 0.050])]
    assert d.base.kind == "differential_drive" and d.base.joints == ["d1", "d2", "theta3"]


def test_load_by_path_equals_bundled_name():
    assert load_description(bundled_robot_path("paper_5dof")).joints == load_description("paper_5dof").joints


def _mutated(old, new, count=1):
    assert PAPER.count(old) >= 1, old
    return PAPER.replace(old, new, count)


BAD = [
    # (what, old text, new text, field named, words expected in the message)
    ("unknown joint type", "type: revolute,  alpha: 0,     a: 150", "type: helical,  alpha: 0,     a: 150",
     "joints[3].type", "expected one of"),
    ("missing field", "    mass: 9.0\n", "", "links[0].mass", "missing"),
    ("wrong row length", "box: [445, 393, 237]", "box: [445, 393]", "links[0].box", "expected 3 values"),
    ("NaN", "a: 168", "a: .nan", "joints[4].a", "finite"),
    ("negative mass", "mass: 9.0", "mass: -9.0", "links[0].mass", "positive"),
    ("invalid inertia", "box: [150, 50, 50]", "inertia: [1.0, 0.1, 0.1, 0, 0, 0]", "links[1].inertia",
     "triangle inequality"),
    ("unknown constraint kind", "kind: differential_drive", "kind: hovercraft", "base.kind", "expected one of"),
    ("unknown field", "    mass: 9.0\n", "    mass: 9.0\n    colour: red\n", "links[0].colour", "unknown field"),
    ("wrong type", "mass: 9.0", "mass: heavy", "links[0].mass", "expected a number"),
    ("bad angle expression", "alpha: -pi/2", "alpha: -tau/2", "joints[0].alpha", "cannot read angle"),
    ("unknown unit", "length_unit: mm", "length_unit: inch", "length_unit", "expected one of"),
    ("unknown link joint", "joint: theta4", "joint: theta9", "links[1].joint", "unknown joint"),
    ("base not first rows", "joints: [d1, d2, theta3]", "joints: [d2, d1, theta3]", "base.joints", "first three"),
    ("list instead of mapping", "task:\n  kind", "task: [1]\nunused:\n  kind", "task", "expected a mapping"),
    ("bad visual shape", "shape: sphere", "shape: cone", "links[2].visuals[1].shape", "expected one of"),
    ("crooked floor", "deg: [0, 90, 0]", "deg: [0, 80, 0]", "world_from_frame0", "floor"),
    # added with "validation with clear errors"
    ("random pose", "rotation: !Rpy {deg: [0, 90, 0]}", "rotation: !Uniform {}", "world_from_frame0",
     "expected a fixed pose"),
    ("NaN rotation", "deg: [0, 90, 0]", "deg: [.nan, 90, 0]", "world_from_frame0.rotation", "finite angles"),
    ("fixed gaussian angle", "rotation: !Rpy {deg: [0, 90, 0]}",
     "rotation: !AngleAxis {angle_deg: !Gaussian {mean: 90}, axis: [0, 1, 0]}", "world_from_frame0.rotation",
     "!Gaussian angle"),
    ("fixed gaussian angles", "rotation: !Rpy {deg: [0, 90, 0]}",
     "rotation: !Rpy {deg: !GaussianVector {mean: [0, 90, 0], stddev: [0, 0, 0]}}", "world_from_frame0.rotation",
     "!Gaussian angle"),
    ("zero rotation axis", "rotation: !Rpy {deg: [0, 90, 0]}", "rotation: !AngleAxis {angle_deg: 90, axis: [0, 0, 0]}",
     "world_from_frame0.rotation", "is not a rotation"),
    ("rotation without tag", "rotation: !Rpy {deg: [0, 90, 0]}", "rotation: {deg: [0, 90, 0]}",
     "world_from_frame0.rotation", "has no type tag; expected one of ['!Identity', '!Rpy'"),
    ("unknown rotation tag", "!Rpy {deg", "!Euler {deg", "world_from_frame0.rotation", "unknown tag !Euler"),
    ("short rpy", "deg: [0, 90, 0]", "deg: [0, 90]", "world_from_frame0.rotation.deg", "expected 3 values"),
    ("translation size", "translation: [0, 0, 0]", "translation: [0, 0]", "world_from_frame0.translation",
     "expected 3 values"),
    ("base frame", "translation: [0, 0, 0]", "translation: [0, 0, 0]\n  base_frame: table",
     "world_from_frame0.base_frame", "expected no base_frame"),
    ("tag on a plain field", "mass: 9.0", "mass: !Rpy 9.0", "links[0].mass", "unexpected tag !Rpy"),
    ("duplicate key", "    mass: 9.0\n", "    mass: 9.0\n    mass: 8.0\n", "links[0].mass", "given twice"),
    ("overflowing angle", "alpha: -pi/2", "alpha: pi**1000", "joints[0].alpha", "cannot read angle"),
    ("huge length", "a: 168", "a: 1.0e+300", "joints[4].a", "expected at most 1e+06 mm"),
    ("huge mass", "mass: 9.0", "mass: 1.0e+300", "links[0].mass", "expected at most 1e+06 kg"),
    ("inertia overflow", "box: [150, 50, 50]", "inertia: [1.0e+300, 1.0e+300, 1.0e+300, 0, 0, 0]",
     "links[1].inertia[0]", "expected at most 1e+09 kg m^2"),
    ("color range", "color: [0.9, 0.6, 0.1, 1.0]", "color: [0.9, 0.6, 1.5, 1.0]", "links[2].visuals[1].color[2]",
     "expected at most 1"),
    ("visual size", "size: [20]", "size: [20, 3]", "links[2].visuals[1].size", "expected 1 values"),
    ("joint name clash", "name: theta5,", "name: base,", "joints[4].name", "clashes"),
    ("joint name suffix", "name: theta4,", "name: theta4_child,", "joints[3].name", "clashes"),
    ("reserved robot name", "name: paper_5dof", "name: WorldModelInstance", "name", "reserves"),
    ("velocity limits size", "axle_track: 381", "axle_track: 381\nactuators: {velocity_limits: [1, 2, 3]}",
     "actuators.velocity_limits", "expected 4 values (one per actuator, n - k = 4"),
    ("torque limit sign", "axle_track: 381", "axle_track: 381\nactuators: {torque_limits: [1, 2, 0, 3]}",
     "actuators.torque_limits[2]", "positive"),
    ("source is not a field", "name: paper_5dof", "name: paper_5dof\nsource: elsewhere", "source", "unknown field"),
]


@pytest.mark.parametrize("what,old,new,field,words", BAD, ids=[b[0] for b in BAD])
def test_malformed_description_names_file_and_field(what, old, new, field, words, tmp_path):
    path = tmp_path / "robot.yaml"
    message = _load_error(path, old, new)
    assert message.startswith(str(path)), message
    assert field in message, message
    assert words in message, message
    assert "\n" not in message


def _load_and_build(path):
    # Geometry checks (a crooked floor) happen when the plant is built.
    from drake_mm.model.robot import Robot
    return Robot(load_description(path))


def _load_error(path, old, new):
    """The one-line message of the DescriptionError that the paper file with `old` → `new` raises."""
    path.write_text(_mutated(old, new))
    with pytest.raises(DescriptionError) as info:
        _load_and_build(path)
    return str(info.value)


def test_missing_file():
    with pytest.raises(DescriptionError, match=r"nowhere\.yaml: file does not exist"):
        load_description("nowhere.yaml")


@pytest.mark.parametrize("text,words", [("joints: [unclosed\n", "is not valid YAML"), ("", "is empty")],
                         ids=["not yaml", "empty"])
def test_unreadable_file(text, words, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(DescriptionError, match=re.escape(f"{path}: {words}")):
        load_description(path)


def test_degrees_and_metres_give_the_same_robot(tmp_path):
    text = (PAPER.replace("length_unit: mm", "length_unit: m").replace("angle_unit: rad", "angle_unit: deg")
            .replace("alpha: -pi/2", "alpha: -90").replace("alpha: pi/2", "alpha: 90")
            .replace("theta: -pi/2", "theta: -90"))
    for mm in ("237", "150", "168", "445", "393", "118.5", "75", "84", "50", "97.5", "40", "190.5",
               "139.5", "381", "20", "25"):
        text = re.sub(rf"(?<![\w.]){re.escape(mm)}(?![\w.])", str(float(mm) / 1000), text)
    path = tmp_path / "robot_si.yaml"
    path.write_text(text)
    a, b = load_description(path), load_description("paper_5dof")
    for ja, jb in zip(a.joints, b.joints):
        for f in ("alpha", "a", "theta", "d"):
            assert getattr(ja, f) == pytest.approx(getattr(jb, f), abs=1e-15)
    assert a.links[0].center_of_mass == pytest.approx(b.links[0].center_of_mass, abs=1e-15)


def test_yaml_1_2_exponents_are_numbers(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(_mutated("mass: 9.0", "mass: 9e0"))
    assert load_description(path).links[0].mass == 9.0


def test_tagged_deterministic_translation_is_accepted(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(_mutated("translation: [0, 0, 0]", "translation: !DeterministicVector {value: [0, 0, 1000]}"))
    assert list(load_description(path).world_from_frame0.translation) == [0.0, 0.0, 1.0]


def test_every_message_is_one_line_with_an_expected_value(tmp_path):
    path = tmp_path / "robot.yaml"
    for what, old, new, field, words in BAD:
        message = _load_error(path, old, new)
        assert "\n" not in message, message
        if what != "crooked floor":   # plant_builder's message (not a loader's) names the fix differently
            assert "; expected" in message, message
