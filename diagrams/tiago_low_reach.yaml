# TIAGo (tiago.yaml; example-robot-data must be installed) reaching low: the gripper goes down to
# z = 0.2 m, 1.0 m ahead. ID + RAC lowers the torso 97 mm below its lower limit (torso_lift_joint
# [0, 0.35] m, from the URDF) and says `limit_exceeded`; the task-space QP holds the torso at 0 and
# bends the arm and drives the base instead, the task still tracked. Compare:
#   drake-mm simulate tiago_low_reach --out out/low_rac
#   drake-mm simulate tiago_low_reach --scenario_text '{controller: {kind: qp}}' --out out/low_qp
#   drake-mm plot out/low_rac out/low_qp
robot: tiago
initial_positions: [0.0, 0.0, 0.0, 0.15, 0.662, -0.609, -0.67, 1.76, -1.76, 1.167, 0.309]
duration: 8.0
reference:
  kind: quintic
  goal: [1.0, 0.2, 0.2, 1.5, -0.1, 2.6]          # x, y, z [m], roll, pitch, yaw [rad]
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0, 16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0, 8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}
formulation: projection
simulator_config: {accuracy: 2.0e-7}
