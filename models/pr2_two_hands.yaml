# The PR2 of pr2.yaml with a task over both hands: the right gripper's pose (6 rows) and the left
# gripper's position (3 rows), r = (right.x_e, ..., right.yaw_e, left.x_e, left.y_e, left.z_e).
# The robot part is pr2.yaml's (example-robot-data's pr2_description; see there).
name: pr2_two_hands
robot_file:
  file: package://example-robot-data/robots/pr2_description/urdf/pr2.urdf
  base_link: base_footprint
  base_kind: omnidirectional
  wheel_joints: []
  caster_joints: []
  actuated_joints: [torso_lift_joint,
                    r_shoulder_pan_joint, r_shoulder_lift_joint, r_upper_arm_roll_joint, r_elbow_flex_joint,
                    r_forearm_roll_joint, r_wrist_flex_joint, r_wrist_roll_joint,
                    l_shoulder_pan_joint, l_shoulder_lift_joint, l_upper_arm_roll_joint, l_elbow_flex_joint,
                    l_forearm_roll_joint, l_wrist_flex_joint, l_wrist_roll_joint]
  locked_joints:
    - {name: head_tilt_joint, position: 0.5}
  end_effector_frame: r_gripper_tool_frame
task:
  frames:
    - {name: right, kind: pose}                                  # the end_effector_frame above
    - {name: left, frame: l_gripper_tool_frame, kind: position}
# As in pr2.yaml: the shoulder lifts' torque unlimited over the URDF's 30 N·m (the real arm's spring
# counterbalance, in neither the file nor the model, carries the arm's weight); null: the file's limit.
actuators:
  torque_limits: [null, null, null, null,                            # x, y, heading, torso
                  null, .inf, null, null, null, null, null,          # right arm, shoulder lift unlimited
                  null, .inf, null, null, null, null, null]          # left arm, likewise
