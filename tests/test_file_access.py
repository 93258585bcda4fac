"""A description reads only files under its own directory and the packages it names (a mesh's
material library must not publish ~/.ssh through Meshcat), and every mesh it reaches exists
(drake_mm/io/file_access.py)."""

from pathlib import Path

import numpy as np
import pytest

from drake_mm.io.resources import models_dir
from drake_mm.description.types import DescriptionError
from drake_mm.model.loader import load_description
from drake_mm.scenario.loading import load_scenario
from drake_mm.io.errors import InputError
from drake_mm.sim.run import run_scenario

URDF_ROBOT = (models_dir() / "paper_5dof_urdf_arm.yaml").read_text()
URDF_ARM = (models_dir() / "paper_arm_2link.urdf").read_text()
CUBE_OBJ = "".join(f"v {x} {y} {z}\n" for x in (0, 0.02) for y in (0, 0.02) for z in (0, 0.02)) + \
    "f 1 2 4 3\nf 5 6 8 7\nf 1 2 6 5\nf 3 4 8 7\nf 1 3 7 5\nf 2 4 8 6\n"


def _robot(tmp_path, mesh_url, obj_text=None, arm_file="arm.urdf", packages=None):
    """The URDF robot with a mesh visual on link2, written in tmp_path/robot."""
    d = tmp_path / "robot"
    d.mkdir(exist_ok=True)
    visual = f'<visual><geometry><mesh filename="{mesh_url}"/></geometry></visual>\n  </link>\n  <joint name="theta4"'
    (d / "arm.urdf").write_text(URDF_ARM.replace('</link>\n  <joint name="theta4"', visual, 1))
    if obj_text is not None:
        (d / "mesh.obj").write_text(obj_text)
    text = URDF_ROBOT.replace("file: package://drake_mm/paper_arm_2link.urdf", f"file: {arm_file}")
    if packages:
        text = text.replace("  mount_joint:", f"  packages: {packages}\n  mount_joint:")
    (d / "robot.yaml").write_text(text)
    return d / "robot.yaml"


@pytest.fixture
def secret(tmp_path):
    path = tmp_path / "secret.txt"
    path.write_text("TOP SECRET\n")
    return path


def test_a_mesh_under_the_description_directory_is_fine(tmp_path):
    d = load_description(_robot(tmp_path, "mesh.obj", CUBE_OBJ))
    assert d.arm_model.joints == [("theta4", "revolute"), ("theta5", "revolute")]


@pytest.mark.parametrize("mtllib", ["{secret}", "../../../../../../../../..{secret}"])
def test_an_obj_whose_material_library_is_outside_the_description_is_refused(tmp_path, secret, mtllib):
    path = _robot(tmp_path, "mesh.obj", f"mtllib {mtllib.format(secret=secret)}\n" + CUBE_OBJ)
    with pytest.raises(DescriptionError) as info:
        load_description(path)
    message = str(info.value)
    assert "arm_model.file" in message and "outside the directories a description may read" in message
    assert str(secret) in message and "mesh.obj" in message


def test_textures_of_a_material_library_and_symlinks_out_are_refused(tmp_path, secret):
    path = _robot(tmp_path, "mesh.obj", "mtllib mesh.mtl\n" + CUBE_OBJ)
    (path.parent / "mesh.mtl").write_text(f"newmtl m\nKd 1 0 0\nmap_Kd {secret}\n")
    with pytest.raises(DescriptionError, match="named in mesh.mtl"):
        load_description(path)
    (path.parent / "mesh.mtl").write_text("newmtl m\nKd 1 0 0\nmap_Kd link.png\n")
    (path.parent / "link.png").symlink_to(secret)   # a link inside pointing outside
    with pytest.raises(DescriptionError, match="outside the directories"):
        load_description(path)


def test_a_scenario_whose_robot_reads_outside_stops_before_meshcat_reads_anything(tmp_path, secret):
    path = _robot(tmp_path, "mesh.obj", f"mtllib {secret}\n" + CUBE_OBJ)
    with pytest.raises(InputError, match=f"{path}: arm_model.file: .*outside the directories"):
        load_scenario(None, f"{{robot: {path}}}")


def test_package_urls_stay_inside_their_package(tmp_path, secret):
    outside = f"package://drake_mm/{'../' * 12}{str(secret.parent)[1:]}/arm.urdf"
    (secret.parent / "arm.urdf").write_text(URDF_ARM)
    with pytest.raises(DescriptionError, match="outside the directories"):
        load_description(_robot(tmp_path, "mesh.obj", CUBE_OBJ, arm_file=outside))


def test_a_missing_mesh_is_found_by_validation(tmp_path):
    with pytest.raises(DescriptionError, match="nothere.obj.* does not exist"):
        load_description(_robot(tmp_path, "package://drake_mm/nothere.obj"))


def test_another_package_is_read_only_when_named_in_arm_model_packages(tmp_path):
    # A name no pip package has: an installed package of the name would be found first (one package lookup).
    pkg = tmp_path / "other-robot-data"
    pkg.mkdir()
    (pkg / "package.xml").write_text('<?xml version="1.0"?><package format="2"><name>other-robot-data</name>'
                                     '<version>1.0.0</version><description>x</description>'
                                     '<maintainer email="a@b.c">a</maintainer><license>BSD</license></package>')
    (pkg / "cube.obj").write_text(CUBE_OBJ)
    url = "package://other-robot-data/cube.obj"
    with pytest.raises(DescriptionError, match="arm_model.packages"):
        load_description(_robot(tmp_path, url))
    path = _robot(tmp_path, url, packages="[{name: other-robot-data, path: ../other-robot-data}]")
    d = load_description(path)
    assert [(n, Path(p).resolve()) for n, p in d.arm_model.resolved_packages] == [("other-robot-data", pkg)]
    result = run_scenario(load_scenario(None, f"{{robot: {path}, duration: 0.05, "
                                              "reference: {goal: [0.3, 0.2, 0.1]}}"))
    assert result.summary["status"] == "ok" and np.all(np.isfinite(result.log["q"]))
