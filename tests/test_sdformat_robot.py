"""A whole robot from an SDFormat file is the same robot as from its URDF (drake_mm/model/robot_file.py).

One small robot written twice: a base link, two drive wheels whose cylinders are turned onto
their axles by the geometry's own pose, and a two-link arm. The wheel radius and the base frame
come from the file in either format, and the model (D, J, the reduced M and m) agrees to 1e-9.
"""

import numpy as np
import pytest

from drake_mm.model.loader import load_description
from drake_mm.model.robot import Robot

HALF_PI = "1.5707963267948966"

URDF = f"""<?xml version="1.0"?>
<robot name="two_formats">
  <link name="base_link">
    <inertial><origin xyz="0.02 0 0.05"/><mass value="10"/>
      <inertia ixx="0.3" iyy="0.4" izz="0.5" ixy="0.01" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="wheel_left">
    <inertial><mass value="1.5"/><inertia ixx="0.003" iyy="0.005" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="-{HALF_PI} 0 0"/><geometry><cylinder radius="0.08" length="0.04"/></geometry></visual>
  </link>
  <link name="wheel_right">
    <inertial><mass value="1.5"/><inertia ixx="0.003" iyy="0.005" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="-{HALF_PI} 0 0"/><geometry><cylinder radius="0.08" length="0.04"/></geometry></visual>
  </link>
  <joint name="wheel_left_joint" type="continuous"><parent link="base_link"/><child link="wheel_left"/>
    <origin xyz="-0.1 0.25 -0.07"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_right_joint" type="continuous"><parent link="base_link"/><child link="wheel_right"/>
    <origin xyz="-0.1 -0.25 -0.07"/><axis xyz="0 1 0"/></joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.15 0 0"/><mass value="2"/>
      <inertia ixx="0.002" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="shoulder" type="continuous"><parent link="base_link"/><child link="upper_arm"/>
    <origin xyz="0.05 0 0.2"/><axis xyz="0 0 1"/></joint>
  <link name="forearm">
    <inertial><origin xyz="0.12 0 0"/><mass value="1.2"/>
      <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow" type="continuous"><parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/></joint>
  <link name="tool">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="tool_joint" type="fixed"><parent link="forearm"/><child link="tool"/>
    <origin xyz="0.25 0 0"/></joint>
</robot>
"""


def _sdf_link(name, pose, mass, com, inertia, visual=""):
    ixx, iyy, izz, ixy = inertia
    return (f"<link name='{name}'><pose>{pose}</pose><inertial><pose>{com} 0 0 0</pose><mass>{mass}</mass>"
            f"<inertia><ixx>{ixx}</ixx><iyy>{iyy}</iyy><izz>{izz}</izz><ixy>{ixy}</ixy><ixz>0</ixz><iyz>0</iyz>"
            f"</inertia></inertial>{visual}</link>")


# The same robot: link poses in the model frame (SDFormat's default), joints at their child links.
WHEEL_VISUAL = (f"<visual name='tyre'><pose>0 0 0 -{HALF_PI} 0 0</pose><geometry><cylinder><radius>0.08</radius>"
                "<length>0.04</length></cylinder></geometry></visual>")


def _sdf_joint(name, kind, parent, child, axis=None):
    axis = f"<axis><xyz>{axis}</xyz></axis>" if axis else ""
    return f"<joint name='{name}' type='{kind}'><parent>{parent}</parent><child>{child}</child>{axis}</joint>"


SDF = ("<?xml version='1.0'?><sdf version='1.9'><model name='two_formats'>"
       + _sdf_link("base_link", "0 0 0 0 0 0", 10, "0.02 0 0.05", (0.3, 0.4, 0.5, 0.01))
       + _sdf_link("wheel_left", "-0.1 0.25 -0.07 0 0 0", 1.5, "0 0 0", (0.003, 0.005, 0.003, 0), WHEEL_VISUAL)
       + _sdf_link("wheel_right", "-0.1 -0.25 -0.07 0 0 0", 1.5, "0 0 0", (0.003, 0.005, 0.003, 0), WHEEL_VISUAL)
       + _sdf_link("upper_arm", "0.05 0 0.2 0 0 0", 2, "0.15 0 0", (0.002, 0.02, 0.02, 0))
       + _sdf_link("forearm", "0.35 0 0.2 0 0 0", 1.2, "0.12 0 0", (0.001, 0.01, 0.01, 0))
       + _sdf_link("tool", "0.6 0 0.2 0 0 0", 0.1, "0 0 0", (1e-4, 1e-4, 1e-4, 0))
       + _sdf_joint("wheel_left_joint", "continuous", "base_link", "wheel_left", "0 1 0")
       + _sdf_joint("wheel_right_joint", "continuous", "base_link", "wheel_right", "0 1 0")
       + _sdf_joint("shoulder", "continuous", "base_link", "upper_arm", "0 0 1")
       + _sdf_joint("elbow", "continuous", "upper_arm", "forearm", "0 1 0")
       + _sdf_joint("tool_joint", "fixed", "forearm", "tool")
       + "</model></sdf>")

DESCRIPTION = """
name: two_formats
robot_file:
  file: %s
  base_link: base_link
  wheel_joints: [wheel_left_joint, wheel_right_joint]
  actuated_joints: [shoulder, elbow]
  end_effector_frame: tool
task: {kind: pose, end_effector_offset: [0, 0, 0]}
"""


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    """{suffix: Robot} of the same robot from robot.urdf and robot.sdf."""
    root = tmp_path_factory.mktemp("two_formats")
    out = {}
    for suffix, text in ((".urdf", URDF), (".sdf", SDF)):
        (root / f"robot{suffix}").write_text(text)
        path = root / f"robot{suffix[1:]}.yaml"
        path.write_text(DESCRIPTION % f"robot{suffix}")
        out[suffix] = Robot(load_description(path))
    return out


def test_sdformat_wheel_cylinders_give_the_radius_and_base_frame(robots):
    for suffix, robot in robots.items():
        d = robot.description
        assert d.base.wheel_radius == pytest.approx(0.08, abs=1e-15), suffix
        assert d.base.axle_track == pytest.approx(0.5, abs=1e-15), suffix
        assert "wheel radius 0.08 m: the wheel links' cylinders" in " ".join(d.robot_file.notes), suffix
        # The base frame at the axle midpoint on the floor: 0.1 m behind base_link, 0.07 + 0.08 below.
        np.testing.assert_allclose(d.arm_model.mount_pose.GetDeterministicValue().translation(),
                                   [0.1, 0.0, 0.15], atol=1e-15)


def test_urdf_and_sdformat_give_the_same_model(robots):
    urdf, sdf = robots[".urdf"], robots[".sdf"]
    assert urdf.position_names == sdf.position_names
    rng = np.random.default_rng(11)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, urdf.num_positions)
        eta = rng.uniform(-1.0, 1.0, urdf.num_actuators)
        for what in ("mass_matrix", "task_jacobian", "reduced_mass_matrix", "configuration_kinematics"):
            np.testing.assert_allclose(getattr(sdf, what)(q), getattr(urdf, what)(q), atol=1e-9, rtol=0,
                                       err_msg=what)
        np.testing.assert_allclose(sdf.reduced_bias(q, eta), urdf.reduced_bias(q, eta), atol=1e-9, rtol=0)
        np.testing.assert_allclose(sdf.task_pose(q), urdf.task_pose(q), atol=1e-9, rtol=0)
