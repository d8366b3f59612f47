# The LPJTS thresholds ε_p = ε_s on |ρ| [m] (eqs. 39/52 on 1/κ(Jd) = |ρ|; lpjts_arch.yaml
# uses 5 mm) swept from 0.25 to 20 mm against the perturbations of lpjts_robustness.yaml
# (same seed and random section, so sample k here is sample k there), robust law: 9 × 20 =
# 180 runs. Compare with the interval of python -m diagrams.thresholds on the campaign's
# worst sensors (see notebooks/05b):
#
#   python -m diagrams.tracking_study models/scenarios/campaigns/lpjts_epsilon_sweep.yaml \
#       --kind robust --sweep
name: lpjts_epsilon_sweep
seed: 2017
runs: 20
base_scenario_file: lpjts_arch.yaml
kinds: [robust]
grid:
  epsilon_p_both: [0.00025, 0.0005, 0.001, 0.0015, 0.0025, 0.005, 0.0075, 0.01, 0.02]
random:
  inertia_scale_1: {uniform: [0.9, 1.1]}
  inertia_scale_2: {uniform: [0.9, 1.1]}
  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.2]}
  controller.model_scale.slot_inertia: {uniform: [0.8, 1.2]}
  controller.model_scale.slider_mass: {uniform: [0.8, 1.2]}
  sensors.encoder_counts_per_revolution: {choices: [131072]}
  sensors.slot_counts_per_revolution: {choices: [4096, 16384, 65536]}
  sensors.delay_samples: {choices: [0, 1]}
