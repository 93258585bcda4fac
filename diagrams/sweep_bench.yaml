# Throughput of the sweep executors (`drake-mm sweep diagrams/sweep_bench.yaml --bench`):
# 16 runs of the paper example (10 s each), gains on a grid and a seeded random start posture.
scenario: paper_5dof
scenario_text: "{duration: 10.0}"
seed: 3
samples: 4
grid:
  controller.K0[0]: [9.0, 16.0, 25.0, 36.0]
random:
  initial_positions[4]: {uniform: [0.3, 0.9]}
