# The car-like variant of the paper robot (models/car_like_6dof.yaml: rear axle,
# one steered front wheel, the paper's two-link arm) follows a line in
# r = (x_e, y_e, psi_e). The goal is ALONG THE HEADING (+0.5 m in x, the base
# starts facing +x) with a 0.2 rad turn the arm takes up: the RAC law of
# eq. 10 never steers by itself (B's delta_dot column is zero; steering acts
# on the task only through B-dot eta), so a lateral goal (y) does not converge
# without a steering layer on top. Numbers are ours.
robot: car_like_6dof
initial_positions: [0.0, 0.0, 0.0, 0.0, 0.3, 0.6]   # x, y [m] (rear axle), heading, delta, theta4, theta5 [rad]
initial_velocities: [0.0, 0.0, 0.0, 0.0]            # v [m/s], delta_dot, theta4_dot, theta5_dot [rad/s]
duration: 10.0
reference:                                          # the line; start = the initial pose
  goal: [0.7477309480383125, 0.17592695181661813, 1.1]   # x_e, y_e [m], psi_e [rad]: f(q0) + (0.5, 0, 0.2)
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}
formulation: projection
log_period: 0.0
