# PAL Robotics' TIAGo (a PMB-2 differential-drive base, a torso lift, a 7-DOF arm, a head and a
# Hey5 hand) from its own URDF: example-robot-data's tiago_description (upstream
# pal-robotics/tiago_robot, Apache-2.0), read from the installed package
# (pip install example-robot-data, or drake_mm's stock_arms extra), not copied here.
# Wheel radius (0.0985 m) and axle track (0.4044 m) come from the file's wheel cylinders and joints.
name: tiago
robot_file:
  file: package://example-robot-data/robots/tiago_description/robots/tiago.urdf
  base_link: base_footprint              # REP 105: on the floor under base_link, x forward, z up
  base_kind: differential_drive
  wheel_joints: [wheel_left_joint, wheel_right_joint]
  caster_joints: []                      # the file's four casters are fixed joints already
  actuated_joints: [torso_lift_joint, arm_1_joint, arm_2_joint, arm_3_joint, arm_4_joint,
                    arm_5_joint, arm_6_joint, arm_7_joint]
  locked_joints:                         # the head looks ahead and down; the hand's joints stay at 0
    - {name: head_2_joint, position: -0.5}
  end_effector_frame: arm_tool_link
task:
  kind: pose                             # (x, y, z, roll, pitch, yaw) of arm_tool_link
  end_effector_offset: [0, 0, 0]
