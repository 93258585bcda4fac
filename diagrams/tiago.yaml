# PAL's TIAGo from its own URDF (models/tiago.yaml; example-robot-data's tiago_description must be
# installed: pip install example-robot-data) tracks a 6-D pose of its arm_tool_link,
# r = (x, y, z, roll, pitch, yaw). The goal moves the tool 0.8 m forward, 0.3 m to the left
# (the base must turn: it cannot slide) and 0.15 m up, and turns it by about 30 deg. Start posture
# (torso 0.15 m, the arm bent in front of the robot) keeps the tool's pitch far from the
# roll-pitch-yaw singularity and the arm's Jacobian well conditioned (smallest singular value 0.28).
# 10 actuators (v, heading rate, torso, 7 arm joints) for 6 task coordinates: 4 redundant (the
# posture objective keeps the arm near its start). Numbers are ours.
robot: tiago
initial_positions: [0.0, 0.0, 0.0, 0.15, 0.662, -0.609, -0.67, 1.76, -1.76, 1.167, 0.309]
duration: 8.0
reference:
  kind: quintic
  goal: [1.163, 0.325, 0.653, 1.5, -0.1, 2.6]          # x, y, z [m], roll, pitch, yaw [rad]
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0, 16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0, 8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}
formulation: projection
# At the default runge_kutta3 @ 1e-6 the projection formulation's step-end |Aᵀq̇| is 2.7e-8;
# 2e-7 keeps it ≤ 1e-8 (measured: 3e-7 → 5.7e-9, 1e-7 → 1.3e-9).
simulator_config: {accuracy: 2.0e-7}
