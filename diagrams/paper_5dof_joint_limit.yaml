# The paper example (paper_5dof.yaml) with the arm's first joint θ4 limited to ±0.35 rad, below the
# 0.41 rad that ID + RAC takes it to on the way (the RAC knows no position limits: the summary says
# `limit_exceeded`). The task-space QP holds θ4 at its limit and still tracks the line: the base and
# θ5 take the motion. Compare:
#   drake-mm simulate paper_5dof_joint_limit --out out/limit_rac
#   drake-mm simulate paper_5dof_joint_limit --scenario_text '{controller: {kind: qp}}' --out out/limit_qp
#   drake-mm plot out/limit_rac out/limit_qp
robot: paper_5dof
initial_positions: [0.0, 0.0, 0.0, 0.3, 0.6]     # d1, d2 [m], theta3, theta4, theta5 [rad]
# [lower, upper] per coordinate of q in place of the robot's (its DH rows have none)
position_limits: [[-.inf, .inf], [-.inf, .inf], [-.inf, .inf], [-0.35, 0.35], [-.inf, .inf]]
duration: 10.0
reference:
  goal: [1.2, 0.6, 1.2]                          # x_e, y_e [m], psi_e [rad]
  duration: 5.0
controller:
  K0: [16.0, 16.0, 16.0]
  K1: [8.0, 8.0, 8.0]
  null_space: {objective: posture, gain: 25.0, damping: 10.0}
formulation: projection
