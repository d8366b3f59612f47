# The 100 perturbation draws of paper_robustness.yaml (same seed and random section, so
# sample k here is sample k there) on the second trajectory, second_crossing.yaml (another
# crossing point, speed and acceleration), for the paper's robust law and robust_tracking.
#
#   python -m diagrams.tracking_study models/scenarios/campaigns/second_crossing_robustness.yaml \
#       --kind robust_tracking --epsilon 0.0764
name: second_crossing_robustness
seed: 2017
runs: 100
base_scenario_file: second_crossing.yaml
kinds: [robust, robust_tracking]
random:
  inertia_scale_1: {uniform: [0.9, 1.1]}
  inertia_scale_2: {uniform: [0.9, 1.1]}
  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.2]}
  encoder_counts_per_revolution: {choices: [131072]}
  delay_samples: {choices: [0, 1]}
