# Where the ideal-model controller stops tracking: the paper example on a real floor
# (formulation contact) with a 0.5 m/s² class reference (the line as a quintic over 3.5 s),
# over the wheels' friction μ and a payload in the gripper (the last link's mass, 0.1 kg
# nominal, scaled; the controller keeps the nominal model). drake-mm sweep
# diagrams/sweep_contact.yaml: results.csv/.npz with the slip columns, error_vs_*.png and
# heatmap.png (peak task error over μ × payload) in out/sweep_contact/.
scenario: paper_5dof
scenario_text: "{formulation: contact, duration: 5.0, reference: {kind: quintic, duration: 3.5}}"
grid:
  contact.friction.static: [0.05, 0.1, 0.2, 0.5, 1.0]
  model_mismatch.mass_scale[2]: [1.0, 10.0, 30.0]
