# A 2-D grid over the RAC gains on a short paper example: drake-mm sweep diagrams/sweep_gains.yaml
# (results.csv/.npz, error_vs_*.png and heatmap.png in out/sweep_gains/).
scenario: paper_5dof
scenario_text: "{duration: 2.0}"
grid:
  controller.K0: [[4.0, 4.0, 4.0], [16.0, 16.0, 16.0], [64.0, 64.0, 64.0]]
  controller.K1: [[4.0, 4.0, 4.0], [8.0, 8.0, 8.0], [16.0, 16.0, 16.0]]
