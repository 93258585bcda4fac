"""Whole robots from their own URDF (`robot_file`, drake_mm/model/robot_file.py).

Against independent references: Pinocchio's URDF parser on the same file with a planar root
joint (D, J, g, Ḃη, m, the end-effector pose to 1e-10), the wheel geometry written in the
file, finite differences; the closed loop in both formulations. A small URDF written here
covers what TIAGo does not (an axle behind the base link's origin and above its frame, damping,
an invalid inertia, packages); example-robot-data's TIAGo is the real robot (skipped without it).
"""

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_converged, pose_derivative, random_states

import drake_mm
from drake_mm.description.types import DescriptionError
from drake_mm.model.loader import load_description
from drake_mm.model.robot import Robot
from drake_mm.scenario.loading import load_scenario
from drake_mm.sim.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]

# A differential-drive base (its link frame 0.15 m above the floor, the axle 0.1 m behind it),
# two wheels of radius 0.08 on continuous joints, a caster, a 3-joint arm (damped), a
# head-like joint to hold, and a link with a physically invalid inertia (products too large).
SMALL_URDF = """<?xml version="1.0"?>
<robot name="small_mm">
  <link name="base_link">
    <inertial><origin xyz="0.02 0 0.05"/><mass value="12"/>
      <inertia ixx="0.3" iyy="0.4" izz="0.5" ixy="0.01" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="package://small_mm_pkg/meshes/base.obj"/></geometry></visual>
  </link>
  <link name="antenna"><inertial><mass value="0.01"/>
      <inertia ixx="2e-6" iyy="2e-6" izz="3e-6" ixy="5e-6" ixz="0" iyz="0"/></inertial></link>
  <joint name="antenna_joint" type="fixed"><parent link="base_link"/><child link="antenna"/>
    <origin xyz="-0.2 0.1 0.2"/></joint>
  <link name="wheel_left"><inertial><mass value="1.5"/>
      <inertia ixx="0.003" iyy="0.003" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><cylinder radius="0.08" length="0.04"/></geometry></collision></link>
  <link name="wheel_right"><inertial><mass value="1.5"/>
      <inertia ixx="0.003" iyy="0.003" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><cylinder radius="0.08" length="0.04"/></geometry></collision></link>
  <joint name="wheel_left_joint" type="continuous"><parent link="base_link"/><child link="wheel_left"/>
    <origin xyz="-0.1 0.25 -0.07" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <dynamics damping="0.5"/></joint>
  <joint name="wheel_right_joint" type="continuous"><parent link="base_link"/><child link="wheel_right"/>
    <origin xyz="-0.1 -0.25 -0.07" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="caster"><inertial><mass value="0.2"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="caster_joint" type="continuous"><parent link="base_link"/><child link="caster"/>
    <origin xyz="0.2 0 -0.12"/><axis xyz="0 0 1"/></joint>
  <link name="torso"><inertial><origin xyz="0 0 0.2"/><mass value="6"/>
      <inertia ixx="0.08" iyy="0.08" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="lift" type="prismatic"><parent link="base_link"/><child link="torso"/>
    <origin xyz="0.05 0 0.1"/><axis xyz="0 0 1"/><limit lower="0" upper="0.3" effort="100" velocity="0.1"/>
    <dynamics damping="100"/></joint>
  <link name="head"><inertial><mass value="1"/>
      <inertia ixx="0.004" iyy="0.004" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="head_pan" type="revolute"><parent link="torso"/><child link="head"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="upper_arm"><inertial><origin xyz="0.15 0 0"/><mass value="2"/>
      <inertia ixx="0.002" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="torso"/><child link="upper_arm"/>
    <origin xyz="0.1 0 0.35" rpy="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="2"/>
    <dynamics damping="1"/></joint>
  <link name="forearm"><inertial><origin xyz="0.12 0 0"/><mass value="1.2"/>
      <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="elbow" type="revolute"><parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <link name="hand"><inertial><origin xyz="0.03 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0005" iyy="0.0005" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="wrist" type="revolute"><parent link="forearm"/><child link="hand"/>
    <origin xyz="0.25 0 0"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/>
    <origin xyz="0.08 0 0" rpy="0 0.4 0"/></joint>
</robot>
"""

SMALL_DESCRIPTION = """
name: small_mm
robot_file:
  file: package://small_mm_pkg/urdf/small_mm.urdf
  base_link: base_link
  wheel_joints: [wheel_left_joint, wheel_right_joint]
  caster_joints: [caster_joint]
  actuated_joints: [lift, shoulder, elbow, wrist]
  locked_joints: [{name: head_pan, position: 0.4}]
  end_effector_frame: tool
task: {kind: pose, end_effector_offset: [0, 0, 0]}
"""


def _package(root: Path, name="small_mm_pkg") -> Path:
    """A ROS package directory: package.xml, urdf/small_mm.urdf, meshes/base.obj."""
    pkg = root / name
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "package.xml").write_text(f'<?xml version="1.0"?><package format="3"><name>{name}</name></package>')
    (pkg / "urdf" / "small_mm.urdf").write_text(SMALL_URDF)
    (pkg / "meshes" / "base.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    return pkg


@pytest.fixture
def small(tmp_path):
    """The small robot's description next to its package (found through the package.xml above it)."""
    pkg = _package(tmp_path)
    path = tmp_path / "small_mm.yaml"
    path.write_text(SMALL_DESCRIPTION.replace("package://small_mm_pkg/urdf/small_mm.urdf",
                                              "small_mm_pkg/urdf/small_mm.urdf"))
    return path, pkg


def _compare_with_pinocchio(robot, rng, prismatic=()):
    pytest.importorskip("pinocchio")   # the `bench` extra; the rest of this file needs only drake_mm
    from drake_mm.benchmarks.peer_robot_file import PinocchioRobotFile
    peer = PinocchioRobotFile(robot.description)
    for q, eta in random_states(rng, robot, 4):
        for i in prismatic:
            q[i] = rng.uniform(0.0, 0.3)
        S = robot.configuration_kinematics(q)
        np.testing.assert_allclose(robot.mass_matrix(q), peer.mass_matrix(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.gravity(q), peer.gravity(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.task_jacobian(q), peer.task_jacobian(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.posture_kinematics_bias(q, eta), peer.posture_kinematics_bias(q, eta),
                                   rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.reduced_bias(q, eta), peer.reduced_bias(q, eta, S), rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.end_effector_pose(q).GetAsMatrix4(), peer.task_pose(q).homogeneous,
                                   rtol=0, atol=1e-12)


# -- the small robot: geometry from the file, held joints, packages ---------------------------------

def test_wheel_geometry_and_base_frame_come_from_the_file(small):
    d = load_description(small[0])
    assert d.base.kind == "differential_drive"
    assert d.base.wheel_radius == pytest.approx(0.08, abs=1e-15)        # the wheels' cylinders
    assert d.base.axle_track == pytest.approx(0.5, abs=1e-15)           # the wheel joints 0.5 m apart
    # P (x, y, heading) sits at the axle midpoint on the floor: 0.1 m behind base_link, 0.07 + 0.08 below.
    X_PR = d.arm_model.mount_pose.GetDeterministicValue()
    np.testing.assert_allclose(X_PR.translation(), [0.1, 0.0, 0.15], atol=1e-15)
    assert d.position_names == ["base_x", "base_y", "base_heading", "lift", "shoulder", "elbow", "wrist"]
    held = dict(d.arm_model.resolved_locked)
    assert held == {"wheel_left_joint": 0.0, "wheel_right_joint": 0.0, "caster_joint": 0.0, "head_pan": 0.4}
    notes = " ".join(d.robot_file.notes + d.arm_model.notes)
    assert "axle track 0.5 m" in notes and "wheel radius 0.08 m" in notes
    assert "damping left out" in notes and "'antenna'" in notes and "products of inertia dropped" in notes


def test_base_frame_is_where_the_wheels_roll(small):
    """At any q the base frame's origin is the wheel-centre midpoint minus r·z, and a motion q̇ = Sη
    moves each wheel centre along the heading at v ∓ φ̇ b/2: the wheels roll without slipping."""
    robot = Robot(load_description(small[0]))
    plant, ctx = robot.plant, robot.plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    left, right = plant.GetBodyByName("wheel_left"), plant.GetBodyByName("wheel_right")
    from pydrake.multibody.tree import JacobianWrtVariable
    for q, eta in random_states(rng, robot, 3):
        plant.SetPositions(ctx, q)
        p_L = left.EvalPoseInWorld(ctx).translation()
        p_R = right.EvalPoseInWorld(ctx).translation()
        np.testing.assert_allclose(0.5 * (p_L + p_R) - [0, 0, 0.08], [q[0], q[1], 0.0], atol=1e-12)
        qdot = robot.configuration_kinematics(q) @ eta
        heading = np.array([math.cos(q[2]), math.sin(q[2]), 0.0])
        for body, sign in ((left, -1.0), (right, 1.0)):
            J = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, body.body_frame(),
                                                        np.zeros(3), plant.world_frame(), plant.world_frame())
            np.testing.assert_allclose(J @ qdot, (eta[0] + sign * eta[1] * 0.25) * heading, atol=1e-12)


def test_small_robot_matches_pinocchio(small, rng):
    """The base frame 0.1 m behind and 0.15 m below the root: the planar joint's subtree is moved."""
    _compare_with_pinocchio(Robot(load_description(small[0])), rng, prismatic=[3])


def test_omnidirectional_robot_file(small, rng):
    """An omnidirectional base (S = I): the base frame is the base link itself; the wheels are held."""
    path, _ = small
    path.write_text(path.read_text().replace("wheel_joints: [wheel_left_joint, wheel_right_joint]",
                                             "base_kind: omnidirectional"))
    robot = Robot(load_description(path))
    assert robot.num_constraints == 0 and robot.num_actuators == robot.num_positions == 7
    X_PR = robot.description.arm_model.mount_pose.GetDeterministicValue()
    np.testing.assert_allclose(X_PR.GetAsMatrix4(), np.eye(4), atol=1e-15)
    _compare_with_pinocchio(robot, rng, prismatic=[3])


def test_packages_through_the_description_ros_package_path_and_unknown(tmp_path, monkeypatch):
    pkg = _package(tmp_path / "elsewhere")
    path = tmp_path / "d.yaml"
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    path.write_text(SMALL_DESCRIPTION)
    with pytest.raises(DescriptionError) as e:
        load_description(path)
    message = str(e.value)
    assert "\n" not in message and "unknown package 'small_mm_pkg'" in message and "robot_file.file" in message
    # the packages map
    path.write_text(SMALL_DESCRIPTION.replace("robot_file:\n", f"robot_file:\n  packages: [{{name: small_mm_pkg, "
                                                               f"path: {pkg}}}]\n"))
    assert load_description(path).base.axle_track == pytest.approx(0.5)
    # ROS_PACKAGE_PATH (the file and its package://small_mm_pkg/ mesh)
    path.write_text(SMALL_DESCRIPTION)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "elsewhere"))
    d = load_description(path)
    assert "ROS_PACKAGE_PATH" in d.robot_file.notes[0]


def test_package_xml_next_to_the_description(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    pkg = _package(tmp_path)
    path = pkg / "small_mm.yaml"      # inside the package: its package.xml names it
    path.write_text(SMALL_DESCRIPTION)
    d = load_description(path)
    assert "package.xml" in d.robot_file.notes[0]
    # named by robot_file.file, the package is one the description may read (drake_mm/io/file_access.py)
    assert ("small_mm_pkg", str(pkg.resolve())) in d.arm_model.resolved_packages


def test_mesh_packages_through_the_model_files_package_xml(small):
    """The file given as a path: its meshes' package://small_mm_pkg/ is the package.xml above it."""
    d = load_description(small[0])
    assert any("package://small_mm_pkg/ resolved to its package.xml" in note for note in d.arm_model.notes)


@pytest.mark.parametrize("change, field, words", [
    ("wheel_joints: [wheel_left_joint, wheel_right_joint]", "robot_file.wheel_joints",
     "wheel_joints: [wheel_right_joint, wheel_left_joint]"),
    ("actuated_joints: [lift, shoulder, elbow, wrist]", r"robot_file.actuated_joints\[1\]",
     "actuated_joints: [lift, sholder, elbow, wrist]"),
    ("actuated_joints: [lift, shoulder, elbow, wrist]", "robot_file.actuated_joints",
     "actuated_joints: [lift, shoulder, elbow, wrist, wheel_left_joint]"),
    ("base_link: base_link", "robot_file.base_link", "base_link: torso"),
    ("end_effector_frame: tool", "robot_file.end_effector_frame", "end_effector_frame: toll"),
    ("locked_joints: [{name: head_pan, position: 0.4}]", "robot_file.locked_joints",
     "locked_joints: [{name: head_tilt, position: 0.4}]"),
    ("locked_joints: [{name: head_pan, position: 0.4}]", r"robot_file.locked_joints\[0\].position: cannot read angle",
     "locked_joints: [{name: head_pan, position: tau/2}]"),
    ("task:", "joints", "joints: [{name: a, type: revolute}]\ntask:"),
    ("task:", "world_from_frame0", "world_from_frame0: {translation: [0, 0, 1]}\ntask:"),
    ("wheel_joints: [wheel_left_joint, wheel_right_joint]", "robot_file.wheel_coordinates",
     "base_kind: omnidirectional\n  wheel_joints: []\n  wheel_coordinates: true"),
])
def test_bad_robot_file_fields_are_one_line_errors(small, change, field, words):
    path, _ = small
    path.write_text(path.read_text().replace(change, words))
    with pytest.raises(DescriptionError, match=field) as e:
        load_description(path)
    assert "\n" not in str(e.value) and str(path) in str(e.value)


def test_model_mismatch_scales_are_refused_for_a_robot_file_robot(small, tmp_path):
    """mass_scale & co. act on description.links, which a robot_file robot does not have: refused, not ignored."""
    from drake_mm.scenario.config import ScenarioError
    path, _ = small
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"robot: {path}\nreference: {{kind: quintic, goal: [1, 0, 0.8, 0, 0, 0]}}\n"
                        "controller: {K0: [16, 16, 16, 16, 16, 16], K1: [8, 8, 8, 8, 8, 8]}\n"
                        "model_mismatch: {mass_scale: [1.2]}\n")
    with pytest.raises(ScenarioError, match="model_mismatch.mass_scale.*model_mismatch.robot"):
        load_scenario(scenario)


def test_wheel_radius_is_needed_without_cylinders(small):
    path, pkg = small
    urdf = pkg / "urdf" / "small_mm.urdf"
    urdf.write_text(SMALL_URDF.replace('<cylinder radius="0.08" length="0.04"/>', '<sphere radius="0.08"/>'))
    with pytest.raises(DescriptionError, match="robot_file.wheel_radius"):
        load_description(path)
    path.write_text(path.read_text().replace("  base_link:", "  wheel_radius: 0.09\n  base_link:"))
    d = load_description(path)
    assert d.base.wheel_radius == pytest.approx(0.09)
    np.testing.assert_allclose(d.arm_model.mount_pose.GetDeterministicValue().translation(), [0.1, 0, 0.16],
                               atol=1e-15)


def test_arm_model_locked_joints(tmp_path):
    """arm_model.locked_joints takes a joint out of q, held at its position (paper arm: theta5 at 0.3 rad)."""
    source = (ROOT / "models" / "paper_5dof_urdf_arm.yaml").read_text()
    path = tmp_path / "locked.yaml"
    path.write_text(source.replace("package://drake_mm/paper_arm_2link.urdf", str(ROOT / "models" /
                                                                                 "paper_arm_2link.urdf"))
                    + "  locked_joints: [{name: theta5, position: 0.3}]\n")
    locked = Robot(load_description(path))
    full = drake_mm.load_robot("paper_5dof_urdf_arm")
    assert locked.position_names == full.position_names[:-1]
    q = np.array([0.2, -0.1, 0.4, 0.7])
    np.testing.assert_allclose(locked.task_pose(q)[:2], full.task_pose(np.append(q, 0.3))[:2], atol=1e-12)


# -- TIAGo from example-robot-data -----------------------------------------------------------------

def _tiago():
    import sysconfig
    for root in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        if (Path(root) / "cmeel.prefix/share/example-robot-data/robots/tiago_description").is_dir():
            return drake_mm.load_robot("tiago")
    pytest.skip("example-robot-data is not installed (pip install example-robot-data)")


@pytest.fixture(scope="module")
def tiago():
    return _tiago()


def test_tiago_description(tiago):
    d = tiago.description
    assert tiago.position_names == ["base_x", "base_y", "base_heading", "torso_lift_joint"] + [
        f"arm_{i}_joint" for i in range(1, 8)]
    assert tiago.num_actuators == 10 and tiago.plant_model.task_size == 6
    assert d.base.wheel_radius == pytest.approx(0.0985, abs=1e-15)
    assert d.base.axle_track == pytest.approx(0.4044, abs=1e-15)
    # REP 105: base_footprint is on the floor under the axle midpoint, so P is base_footprint itself.
    np.testing.assert_allclose(d.arm_model.mount_pose.GetDeterministicValue().GetAsMatrix4(), np.eye(4), atol=1e-15)
    assert dict(d.arm_model.resolved_locked)["head_2_joint"] == -0.5


def test_tiago_matches_pinocchio(tiago, rng):
    _compare_with_pinocchio(tiago, rng, prismatic=[3])


def test_tiago_literal_chain_plant_is_the_same(tiago, rng):
    dh = drake_mm.load_robot("tiago", plant_kind="dh")
    for q, eta in random_states(rng, tiago, 2):
        np.testing.assert_allclose(dh.mass_matrix(q), tiago.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(dh.task_jacobian(q), tiago.task_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(dh.reduced_bias(q, eta), tiago.reduced_bias(q, eta), atol=1e-12)


def test_tiago_model_against_finite_differences(tiago, rng):
    for q, eta in random_states(rng, tiago, 2):
        S, A = tiago.configuration_kinematics(q), tiago.constraint_matrix(q)
        np.testing.assert_allclose(A.T @ S, 0.0, atol=1e-15)
        J_fd = [pose_derivative(tiago, q, e) for e in np.eye(tiago.num_positions)]
        np.testing.assert_allclose(tiago.task_jacobian(q), np.array(J_fd).T, atol=1e-8)


@pytest.mark.parametrize("formulation", ["projection", "reduced"])
def test_tiago_pose_scenario_converges(tiago, formulation):
    scenario = load_scenario(ROOT / "diagrams" / "tiago.yaml", f"{{formulation: {formulation}}}")
    result = run_scenario(scenario)
    assert_converged(tiago, scenario, result)
    # the base drove: the goal is 0.8 m ahead and 0.3 m to the left
    assert np.hypot(*result.log["q"][-1, :2]) > 0.3


# -- the wheels' own joints in q (wheel_coordinates: k = 3, η = wheel rates) ---------------------------

def _with_wheel_coordinates(path: Path, out: Path) -> Path:
    out.write_text(path.read_text().replace("  end_effector_frame:", "  wheel_coordinates: true\n  end_effector_frame:"))
    return out


def _wheel_map(d3):
    """W with η_held = W η_wheels: (v, φ̇) from the wheel rates, the other rates unchanged."""
    r, b = d3.base.wheel_radius, d3.base.axle_track
    (sl, sr), m = d3.robot_file.wheel_signs, d3.num_positions - 3
    W = np.zeros((m, m))   # both η have n₃ − 3 = n₁ − 1 entries
    W[0, :2] = [r * sl / 2, r * sr / 2]
    W[1, :2] = [-r * sl / b, r * sr / b]
    W[2:, 2:] = np.eye(m - 2)
    return W


def _held_q(d3, q3):
    wheels = [d3.position_names.index(n) for n in d3.robot_file.wheel_joints]
    return np.delete(q3, wheels)


def _check_held_plus_spin(robot1, robot3, spin_inertia, rng, wheel_angles=None, bias_atol=1e-10):
    """M₃ = Wᵀ M₁ W + I_axle (wheel rows), m₃ = Wᵀ m₁, B₃ = B₁ W, Ḃ₃η₃ = Ḃ₁(Wη₃): the same robot,
    the wheels' spin added (exact for wheels symmetric about their axles)."""
    d3 = robot3.description
    W = _wheel_map(d3)
    spin = np.zeros(robot3.num_actuators)
    spin[:2] = spin_inertia
    wheels = [d3.position_names.index(n) for n in d3.robot_file.wheel_joints]
    for q3, eta3 in random_states(rng, robot3, 3):
        if wheel_angles is not None:
            q3[wheels] = wheel_angles
        q1 = _held_q(d3, q3)
        S3, A3 = robot3.configuration_kinematics(q3), robot3.constraint_matrix(q3)
        np.testing.assert_allclose(A3.T @ S3, 0.0, atol=1e-15)
        np.testing.assert_allclose(robot3.reduced_mass_matrix(q3), W.T @ robot1.reduced_mass_matrix(q1) @ W
                                   + np.diag(spin), atol=1e-10)
        np.testing.assert_allclose(robot3.reduced_bias(q3, eta3), W.T @ robot1.reduced_bias(q1, W @ eta3),
                                   atol=bias_atol)
        np.testing.assert_allclose(robot3.posture_kinematics(q3), robot1.posture_kinematics(q1) @ W, atol=1e-12)
        np.testing.assert_allclose(robot3.posture_kinematics_bias(q3, eta3),
                                   robot1.posture_kinematics_bias(q1, W @ eta3), atol=1e-10)


def test_wheel_coordinates_are_the_held_model_plus_the_wheels_spin(small, tmp_path, rng):
    path, _ = small
    robot1 = Robot(load_description(path))
    robot3 = Robot(load_description(_with_wheel_coordinates(path, tmp_path / "wheels.yaml")))
    assert robot3.num_constraints == 3 and robot3.num_actuators == robot1.num_actuators
    _check_held_plus_spin(robot1, robot3, 0.005, rng)   # symmetric wheels: at any wheel angle
    _compare_with_pinocchio(robot3, rng, prismatic=[robot3.position_names.index("lift")])


def test_tiago_wheel_coordinates(tiago, tmp_path, rng):
    """TIAGo's wheel inertia is not quite axisymmetric in the file (ixy 4.5e-8 kg m²), so the k = 1
    model (wheels held at 0) is the k = 3 one at wheel angles 0 (elsewhere M differs by ~1e-8), and
    m only up to the Coriolis terms of that asymmetry (∂D/∂θ θ̇ ≠ 0: 7e-9 measured)."""
    d3 = load_description(_with_wheel_coordinates(ROOT / "models" / "tiago.yaml", tmp_path / "tiago_wheels.yaml"))
    robot3 = Robot(d3)
    assert robot3.num_constraints == 3 and robot3.num_actuators == 10
    assert robot3.velocity_names[:2] == ["wheel_left_joint_dot", "wheel_right_joint_dot"]
    assert d3.robot_file.wheel_signs == [1.0, 1.0]
    _check_held_plus_spin(tiago, robot3, 0.00839239692, rng, wheel_angles=0.0, bias_atol=1e-7)   # izz: the axle
    _compare_with_pinocchio(robot3, rng, prismatic=[robot3.position_names.index("torso_lift_joint")])


def test_wheel_coordinates_give_the_same_coasting_motion(small, tmp_path):
    """τ = 0 from the same start: held wheels (k = 1) and wheel angles in q (k = 3) move the base and
    arm alike when the wheels' spin inertia is negligible (1e-9 kg m² about the axle)."""
    from conftest import coast
    path, pkg = small
    urdf = pkg / "urdf" / "small_mm.urdf"
    urdf.write_text(SMALL_URDF.replace('izz="0.005"', 'izz="1e-9"'))
    d1 = load_description(path)
    d3 = load_description(_with_wheel_coordinates(path, tmp_path / "wheels.yaml"))
    q1 = np.array([0.3, -0.2, 0.5, 0.1, 0.4, -0.6, 0.2])
    q3 = np.insert(q1, 3, [0.7, -1.1])   # the wheels' own angles: any start
    assert Robot(d3).position_names[3:5] == ["wheel_left_joint", "wheel_right_joint"]
    eta3 = np.array([4.0, 6.0, 0.05, 0.8, -0.5, 0.6])
    W = _wheel_map(d3)
    duration = 1.0
    for formulation in ("reduced", "projection"):
        _, qs1, _ = coast(d1, q1, W @ eta3, formulation, duration=duration)
        _, qs3, qdots3 = coast(d3, q3, eta3, formulation, duration=duration)
        assert np.linalg.norm(qs1[-1, :2] - q1[:2]) > 0.2   # the base drove
        np.testing.assert_allclose(_held_q(d3, qs3[-1]), qs1[-1], atol=1e-6)
        residual = Robot(d3).constraint_residual(qs3[-1], qdots3[-1])
        assert np.max(np.abs(residual)) < 1e-6


def test_tiago_wheel_coordinates_closed_loop(tmp_path):
    _tiago()
    # The torso's URDF rate limit (0.07 m/s) binds when the wheels are in q (the null space then hands the
    # torso more of the reach) and would make the two runs differ by the limit, not by the coordinates: lifted
    # in both (η[2] is the torso's rate in both).
    unlimited_torso = "\nactuators: {velocity_limits: [null, null, .inf, null, null, null, null, null, null, null]}\n"
    held_robot = tmp_path / "tiago_held.yaml"
    held_robot.write_text((ROOT / "models" / "tiago.yaml").read_text() + unlimited_torso)
    robot = _with_wheel_coordinates(held_robot, tmp_path / "tiago_wheels.yaml")
    text = (ROOT / "diagrams" / "tiago.yaml").read_text().replace("robot: tiago", f"robot: {robot}")
    text = text.replace("initial_positions: [0.0, 0.0, 0.0, 0.15,", "initial_positions: [0.0, 0.0, 0.0, 0.0, 0.0, 0.15,")
    scenario_path = tmp_path / "scenario.yaml"
    scenario_path.write_text(text)
    held = run_scenario(load_scenario(ROOT / "diagrams" / "tiago.yaml",
                                      f"{{robot: {held_robot}, formulation: reduced, duration: 5.5}}"))
    for formulation in ("reduced", "projection"):
        result = run_scenario(load_scenario(scenario_path, f"{{formulation: {formulation}, duration: 5.5}}"))
        s = result.summary
        # The task moves as with the wheels held (below); the null space does not: the RAC's |a − z|² is
        # measured in the wheels' rates here, so the arm takes another share, and this reach takes arm_6_joint
        # 0.58 rad past its URDF limit (the RAC does not know limits; the summary says so, and nothing else).
        assert s["status"] == "ok" or (s["status"] == "limit_exceeded" and "arm_6_joint went" in s["reason"]), \
            s["reason"]
        assert s["final_task_error_norm"] < 1e-6 and s["max_constraint_residual"] <= 1e-8
        # the same task motion as with the wheels held, at the held run's step times
        t, r = result.log["t"], result.log["r"]
        r_at = np.column_stack([np.interp(held.log["t"], t, r[:, k]) for k in range(6)])
        assert np.max(np.abs(r_at - held.log["r"])) < 1e-4   # linear interpolation between steps
        np.testing.assert_allclose(r[-1], held.log["r"][-1], atol=1e-8)


def test_posture_objective_leaves_the_wheel_angles_alone(small, tmp_path):
    """A wheel angle is no posture: the RAC's posture gradient has no wheel component (it would
    pull the wheels back to their start angles and fight the base's motion)."""
    from drake_mm.scenario.controller_config import ControllerConfig
    from drake_mm.systems.controllers import ResolvedAccelerationController
    robot = Robot(load_description(_with_wheel_coordinates(small[0], tmp_path / "wheels.yaml")))
    q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.4, -0.6, 0.2])
    controller = ResolvedAccelerationController(robot.plant, robot.plant_model, ControllerConfig(K0=[16.0] * 6,
                                                                                           K1=[8.0] * 6), q0)
    q = q0 + np.array([0.3, 0.1, 0.2, 1.0, -2.0, 0.05, 0.1, 0.0, -0.1])   # the wheels turned by 1 and -2 rad
    context = robot.plant.CreateDefaultContext()
    robot.plant.SetPositions(context, q)
    eta = np.zeros(robot.num_actuators)
    values = robot.plant_model.evaluate(context, q, np.zeros(robot.num_positions), eta)
    gradient = controller.null_space_gradient(None, values)
    np.testing.assert_allclose(gradient[:2], 0.0, atol=1e-15)                  # the wheel rates
    np.testing.assert_allclose(gradient[2:], [-0.05, -0.1, 0.0, 0.1], atol=1e-15)   # lift, shoulder, elbow, wrist


# -- error texts: the names the user wrote, what to install ---------------------------------------

def test_end_effector_frame_error_lists_the_files_own_names_only(small):
    path, _ = small
    path.write_text(path.read_text().replace("end_effector_frame: tool", "end_effector_frame: toll"))
    with pytest.raises(DescriptionError, match="robot_file.end_effector_frame") as e:
        load_description(path)
    listed = str(e.value).split("expected one of ")[1]
    assert "'tool'" in listed and "'hand'" in listed and "'base_link'" in listed
    assert "_parent" not in listed and "_child" not in listed   # Drake's frames for joint origins
    assert "'small_mm_pkg/urdf/small_mm.urdf'" in str(e.value)   # the file as written, not its resolved path


def test_a_massless_link_of_a_robot_file_names_robot_file_file(small):
    path, pkg = small
    urdf = pkg / "urdf" / "small_mm.urdf"
    hand = ('<link name="hand"><inertial><origin xyz="0.03 0 0"/><mass value="0.5"/>\n      <inertia ixx="0.0005" '
            'iyy="0.0005" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    assert hand in SMALL_URDF
    urdf.write_text(SMALL_URDF.replace(hand, '<link name="hand"/>'))
    with pytest.raises(DescriptionError, match=r"robot_file\.file: link 'hand' of 'small_mm_pkg/urdf/small_mm\.urdf'"):
        load_description(path)


def test_tiago_without_example_robot_data_names_the_pip_package(monkeypatch):
    import sys
    # As if example-robot-data were not installed: no sys.path entry holds its cmeel.prefix/share.
    monkeypatch.setattr(sys, "path", [p for p in sys.path if not (Path(p or ".") / "cmeel.prefix").is_dir()])
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with pytest.raises(DescriptionError, match="robot_file.file") as e:
        load_description("tiago")
    assert "pip install example-robot-data" in str(e.value) and "drake_mm[stock_arms]" in str(e.value)
    assert "\n" not in str(e.value)


def test_paper_robot_draws_its_wheels_where_its_axle_track_puts_them():
    """The drawn wheels (the base link's two cylinders) are centred at ±axle_track/2 across the base,
    one wheel radius above the floor, with the wheel radius: the picture is the model's unicycle."""
    d = load_description("paper_5dof")
    base = d.link_for("theta3")
    wheels = [v for v in base.visuals if v.shape == "cylinder"]
    assert len(wheels) == 2   # the description's values are SI (the file's are mm)
    assert sorted(v.position[1] for v in wheels) == pytest.approx(
        [-d.base.axle_track / 2, d.base.axle_track / 2], abs=1e-12)
    frame3_height = d.joints[2].d   # frame {3} above the floor
    for v in wheels:
        assert v.size[0] == pytest.approx(d.base.wheel_radius, abs=1e-12)
        assert frame3_height + v.position[2] == pytest.approx(d.base.wheel_radius, abs=1e-12)
