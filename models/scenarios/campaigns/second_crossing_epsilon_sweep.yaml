# The ε = ε_s sweep of epsilon_sweep.yaml (14 values × the first 20 perturbation draws of
# paper_robustness.yaml) on the second trajectory, second_crossing.yaml; run it for either
# law with python -m diagrams.tracking_study FILE --kind KIND --sweep.
name: second_crossing_epsilon_sweep
seed: 2017
runs: 20
base_scenario_file: second_crossing.yaml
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
