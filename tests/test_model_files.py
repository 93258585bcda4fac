"""Arms given as URDF / SDFormat files (description field `arm_model`).

models/paper_5dof_urdf_arm.yaml mounts models/paper_arm_2link.urdf (the paper's
two Cyton links as a URDF) on the heading frame {3}; it must be the same robot
as models/paper_5dof.yaml, whose arm is DH rows 4 and 5.
"""

from pathlib import Path

import numpy as np
import pytest

from drake_mm.io.resources import models_dir
from drake_mm.description.types import DescriptionError
from drake_mm.model.loader import load_description
from drake_mm.model.robot import Robot
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

URDF_ROBOT = models_dir() / "paper_5dof_urdf_arm.yaml"
TOL = 1e-12


@pytest.fixture(scope="module", params=["planar", "dh"])
def robot_pair(request):
    return (Robot(load_description("paper_5dof"), request.param),
            Robot(load_description(URDF_ROBOT), request.param))


def test_description_lists_the_file_joints():
    d = load_description(URDF_ROBOT)
    assert [j.name for j in d.joints] == ["d1", "d2", "theta3"]
    assert d.arm_model.joints == [("theta4", "revolute"), ("theta5", "revolute")]
    assert d.num_positions == 5 and d.position_names == ["d1", "d2", "theta3", "theta4", "theta5"]
    assert Path(d.arm_model.path) == models_dir() / "paper_arm_2link.urdf"
    assert d.arm_model.reach == pytest.approx(0.318)


def test_urdf_arm_equals_dh_arm(robot_pair):
    dh, urdf = robot_pair
    assert urdf.position_names == dh.position_names and urdf.velocity_names == dh.velocity_names
    assert urdf.plant_model._gravity_free == dh.plant_model._gravity_free
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-3, 3, 5)
        eta = rng.uniform(-1, 1, dh.num_actuators)
        qdot = rng.uniform(-1, 1, 5)
        np.testing.assert_allclose(urdf.end_effector_pose(q).GetAsMatrix4(),
                                   dh.end_effector_pose(q).GetAsMatrix4(), atol=TOL, rtol=0)
        for name, args in [("task_pose", (q,)), ("task_jacobian", (q,)), ("mass_matrix", (q,)),
                           ("coriolis", (q, qdot)), ("gravity", (q,)), ("posture_kinematics", (q,)),
                           ("posture_kinematics_bias", (q, eta)), ("reduced_mass_matrix", (q,)),
                           ("reduced_bias", (q, eta))]:
            np.testing.assert_allclose(getattr(urdf, name)(*args), getattr(dh, name)(*args),
                                       atol=TOL, rtol=0, err_msg=name)
        # The bias as the controllers see it (one inverse-dynamics pass).
        for robot in (urdf, dh):
            robot._set(q, qdot)
        np.testing.assert_allclose(urdf.plant_model.bias(urdf._context), dh.plant_model.bias(dh._context), atol=TOL, rtol=0)


def test_closed_loop_run_matches_the_dh_robot(paper_run):
    a = paper_run
    b = run_scenario(load_scenario("paper_5dof", f"{{robot: {URDF_ROBOT}}}"))
    assert b.summary["status"] == "ok"
    assert abs(a.summary["final_task_error_norm"] - b.summary["final_task_error_norm"]) <= 1e-9
    np.testing.assert_allclose(b.log["q"][-1], a.log["q"][-1], atol=1e-9)


SDF_ARM = """<?xml version="1.0"?>
<sdf version="1.9">
  <model name="sdf_arm">
    <link name="root"><inertial><mass>0</mass><inertia><ixx>0</ixx><iyy>0</iyy><izz>0</izz>
      <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>
    <link name="l1">
      <pose>0 0 0 0 0 0</pose>
      <inertial><pose>0.075 0 0 0 0 0</pose><mass>0.1</mass>
        <inertia><ixx>4.166666666666668e-05</ixx><iyy>0.00020833333333333335</iyy>
          <izz>0.00020833333333333335</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
    </link>
    <link name="l2">
      <pose>0.150 0 0 0 0 0</pose>
      <inertial><pose>0.084 0 0 0 0 0</pose><mass>0.1</mass>
        <inertia><ixx>4.166666666666668e-05</ixx><iyy>0.00025603333333333334</iyy>
          <izz>0.00025603333333333334</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
    </link>
    <frame name="tip" attached_to="l2"><pose>0.168 0 0 0 0 0</pose></frame>
    <joint name="theta4" type="revolute"><parent>root</parent><child>l1</child>
      <axis><xyz>0 0 1</xyz></axis></joint>
    <joint name="theta5" type="revolute"><parent>l1</parent><child>l2</child>
      <axis><xyz>0 0 1</xyz></axis></joint>
  </model>
</sdf>
"""


def _write_robot(tmp_path, arm_text, suffix=".urdf", **arm_fields):
    """The URDF robot's description in tmp_path with its arm file replaced by `arm_text`."""
    text = URDF_ROBOT.read_text()
    fields = {"file": f"arm{suffix}", "end_effector_frame": "end_effector", **arm_fields}
    text = text.replace("file: package://drake_mm/paper_arm_2link.urdf", f"file: {fields['file']}")
    text = text.replace("end_effector_frame: end_effector", f"end_effector_frame: {fields['end_effector_frame']}")
    if "mount_joint" in fields:
        text = text.replace("mount_joint: theta3", f"mount_joint: {fields['mount_joint']}")
    if arm_text is not None:
        (tmp_path / f"arm{suffix}").write_text(arm_text)
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    return path


def test_sdformat_arm_with_a_relative_path(tmp_path):
    path = _write_robot(tmp_path, SDF_ARM, suffix=".sdf", end_effector_frame="tip")
    urdf = Robot(load_description(path))
    dh = Robot(load_description("paper_5dof"))
    q = np.random.default_rng(3).uniform(-3, 3, 5)
    np.testing.assert_allclose(urdf.end_effector_pose(q).GetAsMatrix4(), dh.end_effector_pose(q).GetAsMatrix4(),
                               atol=TOL, rtol=0)
    np.testing.assert_allclose(urdf.mass_matrix(q), dh.mass_matrix(q), atol=TOL, rtol=0)


URDF_TEXT = (models_dir() / "paper_arm_2link.urdf").read_text()
FLOATING = URDF_TEXT.replace('<joint name="theta5" type="continuous">', '<joint name="theta5" type="floating">')
PLANAR = URDF_TEXT.replace('<joint name="theta5" type="continuous">', '<joint name="theta5" type="planar">')
TWO_ROOTS = URDF_TEXT.replace('<link name="shoulder_mount"/>', '<link name="shoulder_mount"/><link name="loose"/>')
TO_WORLD = URDF_TEXT.replace('<link name="shoulder_mount"/>', '<link name="world"/><link name="shoulder_mount"/>'
                             '<joint name="spin" type="continuous"><parent link="world"/>'
                             '<child link="shoulder_mount"/><axis xyz="0 0 1"/></joint>')
CLASH = URDF_TEXT.replace('"theta5"', '"theta3"')
BAD = [
    ("missing file", None, {}, "arm_model.file", "does not exist"),
    ("floating joint", FLOATING, {}, "arm_model.file", "floating"),
    ("planar joint", PLANAR, {}, "arm_model.file", "1-dof"),
    ("two roots", TWO_ROOTS, {}, "arm_model.file", "root links"),
    ("moving joint to the world", TO_WORLD, {}, "arm_model.file", "world"),
    ("name clash", CLASH, {}, "arm_model.file", "theta3"),
    ("not xml", "this is not a robot", {}, "arm_model.file", "parsed"),
    ("unknown frame", URDF_TEXT, {"end_effector_frame": "gripper"}, "arm_model.end_effector_frame", "link2"),
    ("bad mount", URDF_TEXT, {"mount_joint": "d1"}, "arm_model.mount_joint", "theta3"),
]


@pytest.mark.parametrize("what,arm_text,fields,field,words", BAD, ids=[b[0] for b in BAD])
def test_bad_arm_models(tmp_path, what, arm_text, fields, field, words):
    path = _write_robot(tmp_path, arm_text, **fields)
    with pytest.raises(DescriptionError) as info:
        load_description(path)
    message = str(info.value)
    assert field in message and words in message and str(path) in message, message


def test_unknown_package_url(tmp_path):
    path = _write_robot(tmp_path, None, file="package://drake_mm/nowhere.urdf")
    with pytest.raises(DescriptionError, match="arm_model.file"):
        load_description(path)


def test_closed_form_cli_lumps_the_massless_root_link(capsys):
    from drake_mm.cli.app import main
    assert main(["model", "paper_5dof_urdf_arm"]) == 0   # welded to the base (tests/test_closed_form.py)
    assert "4 bodies, 3 once the welded ones are lumped" in capsys.readouterr().out


def test_mount_pose_is_in_length_unit(tmp_path):
    text = URDF_ROBOT.read_text().replace("file: package://drake_mm/paper_arm_2link.urdf",
                                          f"file: {models_dir() / 'paper_arm_2link.urdf'}")
    text = text.replace("mount_pose: {translation: [0, 0, 0], rotation: !Rpy {deg: [0, 0, 0]}}",
                        "mount_pose: {translation: [100, 20, 30], rotation: !Rpy {deg: [0, 0, 90]}}")
    path = tmp_path / "moved.yaml"
    path.write_text(text)
    moved = Robot(load_description(path))
    dh = Robot(load_description("paper_5dof"))
    q = np.array([0.3, -0.2, 0.4, 0.5, -0.6])
    q_dh = q + np.array([0, 0, 0, np.pi / 2, 0])   # the arm turned by the mount's 90 degrees
    dh._set(q_dh)
    R_W3 = dh.handles.base_body.EvalPoseInWorld(dh._context).rotation().matrix()
    expected = dh.end_effector_pose(q_dh).translation() + R_W3 @ [0.1, 0.02, 0.03]
    np.testing.assert_allclose(moved.end_effector_pose(q).translation(), expected, atol=TOL)
    np.testing.assert_allclose(moved.task_pose(q)[2], dh.task_pose(q_dh)[2], atol=TOL)
