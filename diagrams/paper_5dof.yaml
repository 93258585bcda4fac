# The paper's example (Section 5): the 5-DOF Pioneer 3-DX + Cyton arm follows a
# straight line in task space r = (x_e, y_e, psi_e) that the wheels alone could
# not follow (it asks for sideways motion), under inverse dynamics (eq. 9) +
# resolved-acceleration control (eq. 10-11). The paper gives no numbers for its
# start, goal or gains; these are ours.
robot: paper_5dof
initial_positions: [0.0, 0.0, 0.0, 0.3, 0.6]     # d1, d2 [m], theta3, theta4, theta5 [rad]
initial_velocities: [0.0, 0.0, 0.0, 0.0]         # v [m/s], theta3_dot, theta4_dot, theta5_dot [rad/s]
duration: 10.0
reference:                                       # the line; start = the initial pose
  goal: [1.2, 0.6, 1.2]                          # x_e, y_e [m], psi_e [rad]
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}   # keep the arm near its start posture
formulation: projection
log_period: 0.0      # log every integrator step (error control picks the steps)
