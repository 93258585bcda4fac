"""Arm files as they come (drake_mm/model/arm_file.py): a world joint, <mimic> fingers, zero
inertias, a rotated tool frame; and a stock UR5 from example-robot-data if installed."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_mm.io.resources import models_dir
from drake_mm.description.types import ArmFileNote, DescriptionError
from drake_mm.model.loader import load_description
from drake_mm.model.robot import Robot, load_robot
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

URDF_ROBOT = models_dir() / "paper_5dof_urdf_arm.yaml"
URDF_TEXT = (models_dir() / "paper_arm_2link.urdf").read_text()
TOL = 1e-12


def _robot_with_arm(tmp_path, arm_text, **replace):
    """paper_5dof_urdf_arm.yaml in tmp_path with the arm file `arm_text` (and text replacements)."""
    (tmp_path / "arm.urdf").write_text(arm_text)
    text = URDF_ROBOT.read_text().replace("file: package://drake_mm/paper_arm_2link.urdf", "file: arm.urdf")
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    return path


def _same_robot(a: Robot, b: Robot, seed=5):
    q = np.random.default_rng(seed).uniform(-3, 3, a.num_positions)
    np.testing.assert_allclose(a.end_effector_pose(q).GetAsMatrix4(), b.end_effector_pose(q).GetAsMatrix4(),
                               atol=TOL, rtol=0)
    np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), atol=TOL, rtol=0)


# A stock file's world link: a fixed joint that puts the root 1 m away (the mount decides instead).
STOCK_WORLD = URDF_TEXT.replace('<link name="shoulder_mount"/>', '<link name="world"/><link name="shoulder_mount"/>'
                                '<joint name="world_joint" type="fixed"><parent link="world"/>'
                                '<child link="shoulder_mount"/><origin xyz="1 0 0.5" rpy="0 0 1"/></joint>')


def test_a_fixed_world_joint_is_dropped_with_a_note(tmp_path):
    path = _robot_with_arm(tmp_path, STOCK_WORLD)
    with pytest.warns(ArmFileNote, match="world_joint.*dropped"):
        d = load_description(path)
    assert any("'world_joint'" in note and "dropped" in note for note in d.arm_model.notes)
    assert [name for name, _ in d.arm_model.joints] == ["theta4", "theta5"]
    _same_robot(Robot(d), load_robot("paper_5dof"))   # as if the file had no world link


def test_a_moving_joint_to_the_world_is_rejected(tmp_path):
    turning = STOCK_WORLD.replace('type="fixed"><parent link="world"/>',
                                  'type="continuous"><axis xyz="0 0 1"/><parent link="world"/>')
    assert turning != STOCK_WORLD
    with pytest.raises(DescriptionError, match=r"arm_model.file: .*world_joint.* revolute joint to the world"):
        load_description(_robot_with_arm(tmp_path, turning))


# A finger on link2 that mimics theta5 (multiplier -0.5, offset 0.3): locked at 0.3 rad.
FINGER = """
  <link name="finger">
    <inertial><origin xyz="0.02 0 0"/><mass value="0.05"/>
      <inertia ixx="1e-6" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="finger_joint" type="revolute">
    <parent link="link2"/><child link="finger"/><origin xyz="0.168 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="theta5" multiplier="-0.5" offset="0.3"/>
  </joint>
  <frame name="finger_tip" link="finger" xyz="0.04 0 0" rpy="0 0 0"/>
"""


def test_a_mimic_joint_is_locked_and_said_so(tmp_path):
    path = _robot_with_arm(tmp_path, URDF_TEXT.replace("</robot>", FINGER + "</robot>"),
                           **{"end_effector_frame: end_effector": "end_effector_frame: finger_tip"})
    with pytest.warns(ArmFileNote, match="finger_joint.*mimics 'theta5'.*locked at 0.3 rad"):
        d = load_description(path)
    assert [name for name, _ in d.arm_model.joints] == ["theta4", "theta5"]   # not a joint of q
    robot = Robot(d)
    paper = load_robot("paper_5dof")
    q = np.random.default_rng(2).uniform(-3, 3, 5)
    # Independent reference: the tip is frame {5} turned by the locked 0.3 rad about z5, 4 cm along x.
    X_W5 = paper.end_effector_pose(q)
    X_expected = X_W5 @ RigidTransform(RotationMatrix.MakeZRotation(0.3), [0, 0, 0]) @ RigidTransform([0.04, 0, 0])
    np.testing.assert_allclose(robot.end_effector_pose(q).GetAsMatrix4(), X_expected.GetAsMatrix4(), atol=TOL)
    # The locked finger is mass on link2: the mass matrix is the paper's plus its inertia.
    assert np.all(np.linalg.eigvalsh(robot.mass_matrix(q) - paper.mass_matrix(q)) > -1e-12)
    assert robot.mass_matrix(q)[4, 4] > paper.mass_matrix(q)[4, 4]


def test_a_loaded_description_checks_again_with_the_same_locked_positions(tmp_path):
    """The SI copy holds locked_joints in rad: validate (as model_mismatch runs it) reads 30 deg as 30 deg."""
    from drake_mm.description.checks import validate
    path = _robot_with_arm(tmp_path, URDF_TEXT, **{
        "angle_unit: rad": "angle_unit: deg", "alpha: -pi/2": "alpha: -90", "alpha: pi/2": "alpha: 90",
        "theta: -pi/2": "theta: -90",
        "end_effector_frame: end_effector": "end_effector_frame: end_effector\n  locked_joints: "
                                            "[{name: theta5, position: 30}]"})
    d = load_description(path)
    assert d.arm_model.resolved_locked == [("theta5", pytest.approx(math.pi / 6, abs=1e-15))]
    validate(d)
    assert d.arm_model.resolved_locked == [("theta5", pytest.approx(math.pi / 6, abs=1e-15))]


MASSLESS_LINK2 = URDF_TEXT.replace('<mass value="0.1"/>\n      <inertia ixx="4.166666666666668e-05" '
                                   'iyy="0.00025603333333333334" izz="0.00025603333333333334"',
                                   '<mass value="0"/>\n      <inertia ixx="0" iyy="0" izz="0"')
# A point mass (no rotational inertia) on theta5's axis: it has mass, yet theta5 moves nothing.
POINT_ON_AXIS = URDF_TEXT.replace('<origin xyz="0.084 0 0" rpy="0 0 0"/>\n      <mass value="0.1"/>\n      '
                                  '<inertia ixx="4.166666666666668e-05" iyy="0.00025603333333333334" '
                                  'izz="0.00025603333333333334"',
                                  '<origin xyz="0 0 0.03" rpy="0 0 0"/>\n      <mass value="0.1"/>\n      '
                                  '<inertia ixx="0" iyy="0" izz="0"')


@pytest.mark.parametrize("text", [MASSLESS_LINK2, POINT_ON_AXIS], ids=["massless", "point mass on the axis"])
def test_an_arm_link_that_moves_nothing_is_rejected_naming_it(tmp_path, text):
    assert text != URDF_TEXT
    with pytest.raises(DescriptionError, match=r"arm_model.file: link 'link2' .*moved by joint 'theta5'.*singular"):
        load_description(_robot_with_arm(tmp_path, text))


def test_a_dh_link_with_no_inertia_about_its_axis_is_rejected_naming_it(tmp_path):
    text = (models_dir() / "paper_5dof.yaml").read_text()
    start = text.index("  - joint: theta5")
    end = text.index("\n\n", start)
    # A point mass on z4, theta5's axis (frame {5} is a5 = 168 mm along x5 from it).
    text = text[:start] + "  - {joint: theta5, mass: 0.1, inertia: [0, 0, 0, 0, 0, 0], center_of_mass: [-168, 0, 0]}" \
        + text[end:]
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(DescriptionError, match=r"links\[2\]: the link of joint 'theta5'.*singular"):
        load_description(path)
    ok = text.replace("center_of_mass: [-168, 0, 0]}", "center_of_mass: [0, 0, 0]}")   # m a5² about the axis
    path.write_text(ok)
    assert load_description(path).name == "paper_5dof"


@pytest.mark.parametrize("robot", ["paper_5dof", "puma560_diffdrive", "paper_5dof_urdf_arm"])
def test_a_rotated_tool_frame(tmp_path, robot):
    """[x, y, z, roll, pitch, yaw] in the file's units: X_WE = X_WL · [RPY, p] (an independent composition)."""
    path = models_dir() / f"{robot}.yaml"
    d = load_description(path)
    text = path.read_text().replace("package://drake_mm/paper_arm_2link.urdf", str(models_dir() / "paper_arm_2link.urdf"))
    old = next(line for line in text.splitlines() if line.strip().startswith("end_effector_offset:"))
    scale = {"mm": 1000.0, "m": 1.0}[next(line for line in text.splitlines()
                                          if line.startswith("length_unit:")).split(":")[1].split()[0]]
    angle = 1.0 if "angle_unit: deg" not in text else 180 / math.pi
    rpy, p = np.array([0.4, -0.3, 1.1]), np.array([0.01, 0.02, 0.03])
    values = [float(x) for x in (*(p * scale), *(rpy * angle))]
    moved = tmp_path / f"{robot}.yaml"
    moved.write_text(text.replace(old, old.split(":")[0] + f": {values}"))
    tool, plain = Robot(load_description(moved)), Robot(d)
    X_LE = RigidTransform(RollPitchYaw(rpy), p)
    q = np.random.default_rng(4).uniform(-2, 2, plain.num_positions)
    X_WL = plain.end_effector_pose(q) @ RigidTransform(np.asarray(d.task.end_effector_offset, float)).inverse()
    np.testing.assert_allclose(tool.end_effector_pose(q).GetAsMatrix4(), (X_WL @ X_LE).GetAsMatrix4(), atol=1e-12)


def test_tool_frame_angles_follow_angle_unit_and_bad_sizes_are_rejected(tmp_path):
    text = (models_dir() / "paper_5dof.yaml").read_text()
    old = "end_effector_offset: [0, 0, 0]"
    assert old in text
    path = tmp_path / "r.yaml"
    path.write_text(text.replace(old, "end_effector_offset: [0, 0, 0, 0, 0, pi/2]"))
    assert load_description(path).task.end_effector_offset[5] == pytest.approx(math.pi / 2)
    for bad, field in (("[0, 0, 0, 1]", "task.end_effector_offset"), ("[0, 0, 'x', 0, 0, 0]", r"end_effector_offset\[2\]"),
                       ("[0, 0, 0, 0, 0, 'pie']", r"end_effector_offset\[5\]")):
        path.write_text(text.replace(old, f"end_effector_offset: {bad}"))
        with pytest.raises(DescriptionError, match=field):
            load_description(path)


# -- a stock file: example-robot-data's UR5 (pip install example-robot-data) ------------------------

def _ur5_urdf():
    """example-robot-data's ur5_robot.urdf (a cmeel package: no importable module of its own)."""
    import sysconfig
    for root in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        path = Path(root) / "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
        if path.is_file():
            return path
    pytest.skip("example-robot-data is not installed (pip install example-robot-data)")


UR5_ON_PIONEER = """
name: ur5_on_pioneer
length_unit: mm
joints:
  - {name: d1,     type: prismatic, alpha: -pi/2, a: 0, theta: 0,     d: 0}
  - {name: d2,     type: prismatic, alpha: pi/2,  a: 0, theta: -pi/2, d: 0}
  - {name: theta3, type: revolute,  alpha: 0,     a: 0, theta: 0,     d: 237}
links:
  - {joint: theta3, mass: 9.0, box: [445, 393, 237], center_of_mass: [0, 0, -118.5]}
base: {joints: [d1, d2, theta3], kind: differential_drive}
world_from_frame0: {translation: [0, 0, 0], rotation: !Rpy {deg: [0, 90, 0]}}
task: {kind: pose, end_effector_offset: [0, 0, 0]}
arm_model: {file: %s, mount_joint: theta3, end_effector_frame: tool0,
            packages: [{name: example-robot-data, path: %s}]}
"""
# Universal Robots' published DH parameters of the UR5 (standard DH, m): from its "base" frame to tool0.
UR5_DH = [(0.089159, 0.0, math.pi / 2), (0.0, -0.425, 0.0), (0.0, -0.39225, 0.0),
          (0.10915, 0.0, math.pi / 2), (0.09465, 0.0, -math.pi / 2), (0.0823, 0.0, 0.0)]


def _ur5_fk(q):
    X = np.eye(4)
    for (d, a, alpha), theta in zip(UR5_DH, q):
        ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
        X = X @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                          [0, sa, ca, d], [0, 0, 0, 1]])
    return X


def test_stock_ur5_mounts_and_matches_its_published_dh(tmp_path):
    path = tmp_path / "ur5.yaml"
    urdf = _ur5_urdf()
    # A description reads only its directory and the packages it names (drake_mm/io/file_access.py).
    path.write_text(UR5_ON_PIONEER % (urdf, urdf.parents[3]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = load_description(path)
    notes = " ".join(d.arm_model.notes)
    assert "'world_joint'" in notes and "<collision>" in notes
    assert [n for n, _ in d.arm_model.resolved_packages] == ["example-robot-data"]
    assert any(issubclass(w.category, ArmFileNote) for w in caught)
    robot = Robot(d)
    assert robot.num_positions == 9 and robot.num_actuators == 8
    assert robot.description.arm_model.joints[0] == ("shoulder_pan_joint", "revolute")
    # tool0 in the arm's "base" frame (the UR controller's) against the DH chain.
    plant, ctx = robot.plant, robot.plant.CreateDefaultContext()
    q = np.concatenate([[0.1, -0.2, 0.3], np.random.default_rng(7).uniform(-3, 3, 6)])
    plant.SetPositions(ctx, q)   # the planar plant's order is the description's (test_model_files)
    X_WB = plant.GetFrameByName("base").CalcPoseInWorld(ctx)
    X_WT = plant.GetFrameByName("tool0").CalcPoseInWorld(ctx)
    np.testing.assert_allclose((X_WB.inverse() @ X_WT).GetAsMatrix4(), _ur5_fk(q[3:]), atol=1e-9)
    np.testing.assert_allclose(robot.end_effector_pose(q).GetAsMatrix4(), X_WT.GetAsMatrix4(), atol=1e-12)
    # And it runs: a 0.5 s closed loop towards a pose 5 cm away, with the meshes in the replay.
    q0 = np.array([0, 0, 0, 0, -1.2, 1.4, -0.5, 1.2, 0.0])
    goal = (robot.task_pose(q0) + [0.05, 0, 0, 0, 0, 0]).tolist()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmFileNote)   # said above
        scenario = load_scenario(None, f"{{robot: {path}, duration: 0.5, initial_positions: {q0.tolist()}, "
                                       f"reference: {{goal: {goal}, duration: 0.5}}, "
                                       "controller: {K0: [16, 16, 16, 16, 16, 16], K1: [8, 8, 8, 8, 8, 8]}}")
    result = run_scenario(scenario, tmp_path / "out")
    assert result.summary["status"] == "ok", result.summary["reason"]
    assert result.summary["final_task_error_norm"] < 0.05


BOX_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
WITH_MESH = URDF_TEXT.replace('<geometry><box size="0.150 0.05 0.05"/></geometry>',
                              '<geometry><mesh filename="package://my_arm/meshes/box.obj" scale="0.1 0.05 0.05"/>'
                              '</geometry>')


def test_package_urls_resolve_through_arm_model_packages_or_an_ancestor(tmp_path):
    assert WITH_MESH != URDF_TEXT
    mesh_dir = tmp_path / "my_arm" / "meshes"
    mesh_dir.mkdir(parents=True)
    (mesh_dir / "box.obj").write_text(BOX_OBJ)
    path = _robot_with_arm(tmp_path, WITH_MESH)
    with pytest.raises(DescriptionError, match=r"unknown package 'my_arm'.*expected arm_model.packages: "
                                               r"\[\{name: my_arm"):
        load_description(path)
    listed = path.read_text().replace("  end_effector_frame: end_effector",
                                      "  end_effector_frame: end_effector\n  packages: [{name: my_arm, path: my_arm}]")
    path.write_text(listed)
    d = load_description(path)
    assert d.arm_model.resolved_packages == [("my_arm", str(tmp_path / "my_arm"))] and not d.arm_model.notes
    # A file inside the package's own directory finds it without being told.
    inside = tmp_path / "my_arm" / "urdf"
    inside.mkdir()
    (inside / "arm.urdf").write_text(WITH_MESH)
    path.write_text(URDF_ROBOT.read_text().replace("file: package://drake_mm/paper_arm_2link.urdf",
                                                   "file: my_arm/urdf/arm.urdf"))
    with pytest.warns(ArmFileNote, match="package://my_arm/ resolved"):
        d = load_description(path)
    _same_robot(Robot(d), load_robot("paper_5dof"))


PANDA_ON_OMNI_BASE = UR5_ON_PIONEER.replace("name: ur5_on_pioneer", "name: panda_on_omni").replace(
    "kind: differential_drive", "kind: omnidirectional").replace(
    "arm_model: {file: %s, mount_joint: theta3, end_effector_frame: tool0,\n"
    "            packages: [{name: example-robot-data, path: %s}]}",
    "arm_model: {file: package://example-robot-data/robots/panda_description/urdf/panda.urdf, mount_joint: theta3,\n"
    "            end_effector_frame: panda_hand_tcp, locked_joints: [{name: panda_finger_joint1, position: 0}]}")


def test_a_pip_installed_package_url_names_the_arm_file_as_it_names_a_robot_file(tmp_path):
    _ur5_urdf()   # skips without example-robot-data
    assert "package://example-robot-data" in PANDA_ON_OMNI_BASE
    path = tmp_path / "panda.yaml"
    path.write_text(PANDA_ON_OMNI_BASE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmFileNote)
        d = load_description(path)
        tiago = load_description("tiago")
    # The same package found the same way for arm_model.file as for tiago's robot_file.file.
    assert dict(d.arm_model.resolved_packages)["example-robot-data"] == \
        dict(tiago.arm_model.resolved_packages)["example-robot-data"]
    robot = Robot(d)
    assert robot.num_positions == 10 and robot.description.arm_model.joints[0] == ("panda_joint1", "revolute")
