<?xml version="1.0"?>
<!-- The paper's two Cyton arm links (Salazar-Silva et al., Section 5, Table 2 rows 4
     and 5) as a URDF: the same arm as the DH rows theta4, theta5 of paper_5dof.yaml.
     Link frames sit at their joint (not at the far end, as DH frames do), so each
     uniform 50 x 50 mm box of 0.1 kg has its centre of mass at +length/2 along x.
     Both joints turn about z (world up once mounted on frame {3});
     "end_effector" is the tip of the second link, DH frame {5}. The root link
     "shoulder_mount" is massless (the description welds it to the base). -->
<robot name="paper_arm_2link">
  <link name="shoulder_mount"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="4.166666666666668e-05" iyy="0.00020833333333333335" izz="0.00020833333333333335"
               ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.075 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.150 0.05 0.05"/></geometry>
      <material name="light_grey"><color rgba="0.7 0.7 0.75 1.0"/></material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.084 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="4.166666666666668e-05" iyy="0.00025603333333333334" izz="0.00025603333333333334"
               ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.084 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.168 0.05 0.05"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.55 1.0"/></material>
    </visual>
    <visual>
      <origin xyz="0.168 0 0.025" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="orange"><color rgba="0.9 0.6 0.1 1.0"/></material>
    </visual>
  </link>
  <joint name="theta4" type="continuous">
    <parent link="shoulder_mount"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="theta5" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.150 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <!-- The end effector, DH frame {5}: a Drake URDF frame (no massless link). -->
  <frame name="end_effector" link="link2" xyz="0.168 0 0" rpy="0 0 0"/>
</robot>
