# How tight a joint limit each controller holds, and what it costs the task: the paper example with
# θ4 limited to ±L for L from 0.45 rad (never reached) down to 0.30 rad, under ID + RAC (which knows
# no limits) and under the task-space QP. drake-mm sweep sweep_joint_limit (out/sweep_joint_limit/:
# results.csv with max_position_limit_violation and the task error per run, and the plots).
scenario: paper_5dof_joint_limit
scenario_text: "{duration: 8.0}"
grid:
  position_limits[3]: [[-0.45, 0.45], [-0.40, 0.40], [-0.35, 0.35], [-0.30, 0.30]]
  controller.kind: [rac, qp]
