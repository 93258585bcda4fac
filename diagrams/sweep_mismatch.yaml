# Monte Carlo over model mismatch: the true base mass (link 0) on a grid, the arm's
# masses and the second arm joint's start drawn at random (seeded: every run reproducible).
scenario: paper_5dof
scenario_text: "{duration: 2.0}"
seed: 1
samples: 3
grid:
  model_mismatch.mass_scale[0]: [0.8, 1.0, 1.25, 1.5]
random:
  model_mismatch.mass_scale[1]: {normal: [1.0, 0.2]}
  initial_positions[4]: {uniform: [0.3, 0.9]}
