# The paper's "at least 10 successful crossings" (Six et al. 2017, §4) as a random
# campaign: the return trip A → B → A of paper.yaml (two Type 2 crossings), the
# controller's model wrong by up to ±10 % on each Z_ii and on m and ×[0.8, 1.2] on the
# friction, 2^17-count encoders, 0 or 1 sample of transport delay. The robust computed
# torque and the two baselines (classical CTC, PD with friction compensation) run on the
# same 100 perturbation draws (300 runs).
#
#   python -m diagrams.campaign models/scenarios/campaigns/paper_robustness.yaml \
#       --out out/campaigns/paper_robustness --workers 2
name: paper_robustness
seed: 2017
runs: 100
base_scenario_file: paper.yaml
kinds: [robust, classical, pd]
random:
  inertia_scale_1: {uniform: [0.9, 1.1]}
  inertia_scale_2: {uniform: [0.9, 1.1]}
  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.2]}
  encoder_counts_per_revolution: {choices: [131072]}
  delay_samples: {choices: [0, 1]}
