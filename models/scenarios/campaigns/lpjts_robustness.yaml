# The slotted five-bar (LPJTS case) as a random campaign: the arch through the pivot A3 of
# lpjts_arch.yaml (the criterion θ̈(t_s) = 0 holds), the controller's model wrong by up to
# ±10 % on the five-bar's Z_ii and m, ×[0.8, 1.2] on the friction and ±20 % on the guide
# (slot inertia I3, slider mass m_s), 2^17-count active encoders, a slot encoder of 2^12
# to 2^16 counts per revolution, 0 or 1 sample of transport delay. The LPJTS-robust law,
# the classical one and robust_tracking (slot_share projection, delay prediction, adapted
# model correction) run on the same 30 perturbation draws (90 runs).
#
#   python -m diagrams.campaign models/scenarios/campaigns/lpjts_robustness.yaml \
#       --out out/campaigns/lpjts_robustness --workers 2
name: lpjts_robustness
seed: 2017
runs: 30
base_scenario_file: lpjts_arch.yaml
kinds: [robust, classical, robust_tracking]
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
