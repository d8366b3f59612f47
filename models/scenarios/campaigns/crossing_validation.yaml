# Crossing validation with failures (issue 14): the paper's return trip, encoders and
# delays as in paper_robustness, the controller's model wrong by ±10 % (×[0.8, 1.2] on
# friction), and crossings that succeed (ε = 0.1, ω = 30 rad/s), bounce back (ε = ε_s =
# 0.02 under model error), are prevented by a 1 N·m torque limit, or lag behind the plan
# (ω = 12 rad/s). The supervisor holds the end-effector when a crossing is not validated.
# 2 bases × 2 ε × 2 ω × 30 samples = 240 runs.
#
#   python -m diagrams.crossing_campaign models/scenarios/campaigns/crossing_validation.yaml \
#       --out out/campaigns/crossing_validation --workers 2
name: crossing_validation
seed: 14
runs: 30
scenario_files: [paper.yaml, paper_torque_limited.yaml]
kinds: [robust]
base_scenario:
  supervisor: {validation: true, reaction: hold}
grid:
  epsilon_both: [0.1, 0.02]
  natural_frequency: [30.0, 12.0]
random:
  inertia_scale_1: {uniform: [0.9, 1.1]}
  inertia_scale_2: {uniform: [0.9, 1.1]}
  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.2]}
  encoder_counts_per_revolution: {choices: [131072]}
  delay_samples: {choices: [0, 1]}
