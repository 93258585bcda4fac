# Willow Garage's PR2 from its own URDF: example-robot-data's pr2_description (BSD; read from the
# installed package, `pip install example-robot-data` or the `stock_arms` extra, not copied here).
# Its base rolls on four powered casters that steer: holonomic in the plane, so the base kind is
# omnidirectional (x, y, heading all actuated, S = I, no constraint). The file's casters and their
# wheels are fixed joints already; the telescoping torso and both 7-DOF arms move; the head, the tilting
# laser and the grippers are held (every joint not in actuated_joints is welded, at 0 unless locked).
# q = (x, y, heading, torso, the right arm's 7 joints, the left arm's 7): 18 coordinates, 18 actuators.
name: pr2
robot_file:
  file: package://example-robot-data/robots/pr2_description/urdf/pr2.urdf
  base_link: base_footprint              # REP 105: on the floor under base_link, x forward, z up
  base_kind: omnidirectional
  wheel_joints: []                       # the casters are fixed in the file: nothing to hold
  caster_joints: []
  actuated_joints: [torso_lift_joint,
                    r_shoulder_pan_joint, r_shoulder_lift_joint, r_upper_arm_roll_joint, r_elbow_flex_joint,
                    r_forearm_roll_joint, r_wrist_flex_joint, r_wrist_roll_joint,
                    l_shoulder_pan_joint, l_shoulder_lift_joint, l_upper_arm_roll_joint, l_elbow_flex_joint,
                    l_forearm_roll_joint, l_wrist_flex_joint, l_wrist_roll_joint]
  locked_joints:
    - {name: head_tilt_joint, position: 0.5}   # looks ahead and down at its hands
  end_effector_frame: r_gripper_tool_frame
task:
  kind: pose                             # (x, y, z, roll, pitch, yaw) of the right gripper's tool frame
  end_effector_offset: [0, 0, 0]
# The file's velocity and effort limits hold (drake_mm reads them) but for the shoulder lifts': PR2's arms
# are counterbalanced by springs, which neither the file nor drake_mm's model has, so its 30 N·m is the
# motor's share only; here each shoulder lift carries its arm's weight (42 N·m in diagrams/pr2.yaml's reach,
# measured), so their torque is left unlimited (.inf). null: the file's limit.
actuators:
  torque_limits: [null, null, null, null,                            # x, y, heading, torso
                  null, .inf, null, null, null, null, null,          # right arm, shoulder lift unlimited
                  null, .inf, null, null, null, null, null]          # left arm, likewise
