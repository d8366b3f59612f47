# Head to head (issue 15): the singularity-robust computed torque (Six et al. 2017), the
# time-varying LQR around the plan (Bordalba, Porta, Ros 2018), and the two baselines
# (PD with friction compensation, classical CTC), on the SAME 100 perturbation draws as
# paper_robustness (same seed, same random section: the controller's model wrong by up
# to ±10 % on each Z_ii and on m, ×[0.8, 1.2] on the friction, 2^17-count encoders,
# 0 or 1 sample of delay). The TVLQR is solved on each draw's (wrong) model; the solve
# is cached on disk, so a second run of the campaign does not repeat it.
#
#   python -m diagrams.campaign models/scenarios/campaigns/controller_comparison.yaml \
#       --out out/campaigns/controller_comparison --workers 2
name: controller_comparison
seed: 2017
runs: 100
base_scenario_file: paper.yaml
kinds: [robust, tvlqr, pd, classical]
random:
  inertia_scale_1: {uniform: [0.9, 1.1]}
  inertia_scale_2: {uniform: [0.9, 1.1]}
  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.2]}
  encoder_counts_per_revolution: {choices: [131072]}
  delay_samples: {choices: [0, 1]}
