# Both PR2 hands at once (models/pr2_two_hands.yaml: the right gripper's pose and the left gripper's
# position, 9 task rows; example-robot-data's pr2_description must be installed): the right gripper
# moves as in pr2.yaml (0.7 m forward, 0.45 m left, 0.1 m down, turning) while the left one moves
# 0.7 m forward, 0.5 m left and 0.12 m down beside it. 18 actuators for 9 rows: the base, the torso and
# both arms share the motion, the posture objective takes the 9 redundant directions. Numbers are ours.
robot: pr2_two_hands
initial_positions: [0.0, 0.0, 0.0, 0.1,
                    -0.4, 0.3, -0.8, -1.4, 0.3, -0.7, 0.2,
                    0.4, 0.3, 0.8, -1.4, -0.3, -0.7, -0.2]
duration: 8.0
reference:
  kind: quintic
  # right: x, y, z [m], roll, pitch, yaw [rad]; left: x, y, z [m]
  goal: [1.285, 0.334, 1.019, -1.0, -0.8, 2.0,
         1.285, 0.616, 1.0]
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0, 16.0, 16.0, 16.0, 16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}
formulation: projection
