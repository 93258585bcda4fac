"""Joint position limits in the description: a DH row's `limits` (in the file's units) and an arm or
whole-robot file's own <limit lower upper>, as Robot.description.position_limits() gives them in SI."""

import re

import numpy as np
import pytest
from conftest import load_example_robot

import drake_mm
from drake_mm.description.paths import bundled_robot_path
from drake_mm.description.types import DescriptionError

ROW = "  - {name: theta4, type: revolute,  alpha: 0,     a: 150, theta: 0,     d: 0}"


def _paper_with(tmp_path, row: str):
    text = bundled_robot_path("paper_5dof").read_text()
    assert ROW in text
    text = text.replace(ROW, row)
    path = tmp_path / "paper.yaml"
    path.write_text(text)
    return path


def test_a_dh_row_limits_are_in_the_files_units(tmp_path):
    """The paper file is in mm and rad: a prismatic row's limits in mm come out in m, a revolute row's in rad."""
    path = _paper_with(tmp_path, ROW.replace("d: 0}", "d: 0, limits: [-.inf, 0.35]}"))
    d1 = "  - {name: d1,     type: prismatic, alpha: -pi/2, a: 0,   theta: 0,     d: 0}"
    path.write_text(path.read_text().replace(d1, d1.replace("d: 0}", "d: 0, limits: [-500, 2000]}")))
    lower, upper = drake_mm.load_description(path).position_limits()
    assert (lower[0], upper[0]) == (-0.5, 2.0)
    assert upper[3] == 0.35 and lower[3] == -np.inf
    assert np.all(np.isinf(upper[[1, 2, 4]])) and np.all(np.isinf(lower[[1, 2, 4]]))


@pytest.mark.parametrize("limits, words", [
    ("[1.0, 0.5]", "joints[3].limits: lower 1 is above upper 0.5"),
    ("[.nan, 0.5]", "joints[3].limits: is [nan, 0.5]; expected numbers, not NaN"),
    ("[0.5]", "joints[3].limits: is [0.5]; expected [lower, upper]"),
])
def test_bad_limits_are_one_line_naming_the_row(tmp_path, limits, words):
    path = _paper_with(tmp_path, ROW.replace("d: 0}", f"d: 0, limits: {limits}}}"))
    with pytest.raises(DescriptionError, match=re.escape(words)):
        drake_mm.load_description(path)


def test_a_robot_files_joint_limits_come_from_the_file():
    """TIAGo's URDF: torso_lift_joint [0, 0.35] m, arm_1_joint [0, 2.74889357] rad (its <limit> values);
    the base coordinates unlimited."""
    d = load_example_robot("tiago", "tiago_description").description   # skips only when it is not installed
    lower, upper = d.position_limits()
    names = d.position_names
    assert (lower[names.index("torso_lift_joint")], upper[names.index("torso_lift_joint")]) == (0.0, 0.35)
    assert upper[names.index("arm_1_joint")] == pytest.approx(2.74889357, abs=1e-8)
    assert np.all(np.isinf(lower[:3])) and np.all(np.isinf(upper[:3]))
