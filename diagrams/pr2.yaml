# Willow Garage's PR2 from its own URDF (models/pr2.yaml; example-robot-data's pr2_description must
# be installed: pip install example-robot-data) moves its right gripper 0.7 m forward, 0.45 m to the
# left and 0.1 m down while turning it: the holonomic base, the torso and the right arm share the
# motion (18 actuators for a 6-D pose: 12 redundant, the posture objective keeps both arms near their
# start). Start posture: torso 0.1 m up, both arms bent in front of the robot (the right arm's Jacobian
# smallest singular value 0.18, the gripper's pitch -1.0 rad, away from roll-pitch-yaw's ±π/2). Numbers
# are ours.
robot: pr2
initial_positions: [0.0, 0.0, 0.0, 0.1,
                    -0.4, 0.3, -0.8, -1.4, 0.3, -0.7, 0.2,
                    0.4, 0.3, 0.8, -1.4, -0.3, -0.7, -0.2]
duration: 8.0
reference:
  kind: quintic
  goal: [1.285, 0.334, 1.019, -1.0, -0.8, 2.0]          # x, y, z [m], roll, pitch, yaw [rad]
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0, 16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0, 8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}
formulation: projection
