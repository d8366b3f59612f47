# The thresholds of the robust computed torque, ε = ε_s (eqs. 39 and 52; the paper uses
# 0.1), swept from 0.02 to 0.45 (the issue asks for 0.05 … 0.25; the ends show where it
# breaks; 0.04, 0.045, 0.065 and 0.07 resolve the lower ends of both laws, where the
# threshold tool predicts them) against the perturbations of paper_robustness.yaml: same
# seed and same random section, so sample k here is sample k there. 14 × 20 = 280 runs,
# robust controller only. Where crossing fails, the summary's reasons say why.
#
#   python -m diagrams.campaign models/scenarios/campaigns/epsilon_sweep.yaml \
#       --out out/campaigns/epsilon_sweep --workers 2
name: epsilon_sweep
seed: 2017
runs: 20
base_scenario_file: paper.yaml
kinds: [robust]
grid:
  epsilon_both: [0.02, 0.03, 0.04, 0.045, 0.05, 0.065, 0.07, 0.075, 0.1, 0.15, 0.2, 0.25, 0.35, 0.45]
random:
  inertia_scale_1: {uniform: [0.9, 1.1]}
  inertia_scale_2: {uniform: [0.9, 1.1]}
  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.2]}
  encoder_counts_per_revolution: {choices: [131072]}
  delay_samples: {choices: [0, 1]}
