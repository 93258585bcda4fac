# A PUMA 560 on the paper's differential-drive base (models/puma560_diffdrive.yaml)
# tracks a 6-D pose: position and orientation of the tool frame, r = (x, y, z,
# roll, pitch, yaw). The quintic interpolates the six numbers (so the
# orientation follows the roll-pitch-yaw straight line); the controller's
# orientation error is the exact log(R_d R_e^T). The goal moves the tool
# 0.8 m forward and 0.45 m sideways (the base must turn: it cannot slide),
# 0.13 m down, and turns it by about 45 deg. Start posture: elbow up, wrist
# bent (q3 = -90 deg, q5 = 45 deg), which puts the tool frame at RPY = 0,
# far from the RPY singularity pitch = +-90 deg and from arm singularities.
# 8 actuators for 6 task coordinates: 2 redundant (the posture objective
# keeps the arm near its start). Numbers are ours.
robot: puma560_diffdrive
initial_positions: [0.0, 0.0, 0.0, 0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0]
initial_velocities: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # v, theta3_dot, j1..j6 rates
duration: 8.0
reference:
  kind: quintic
  goal: [1.425, 0.3, 0.75, 0.3, -0.4, 0.5]          # x, y, z [m], roll, pitch, yaw [rad]
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0, 16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0, 8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}
formulation: projection
log_period: 0.0
# The PUMA's 6-D pose task drifts more per step than the paper robot: at the default
# runge_kutta3 @ 1e-6 the projection formulation's step-end |Aᵀq̇| is 5e-8; 2e-7 keeps
# it ≤ 1e-8 (measured: 1e-6 → 5.2e-8, 3e-7 → 1.0e-8, 1e-7 → 1.6e-9).
simulator_config: {accuracy: 2.0e-7}
