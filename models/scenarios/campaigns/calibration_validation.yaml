# Crossing validation under calibration errors: crossing_validation.yaml's runs (the
# paper's return trip; crossings that succeed, bounce back at ε = ε_s = 0.02, are prevented
# by a 1 N·m torque limit or lag behind the plan at ω = 12 rad/s; the controller's model
# wrong by ±10 %, ×[0.8, 1.2] on friction; 2^17-count encoders, delay 0-1) on a simulated
# robot whose base joints and link lengths are off by up to ±0.2 mm and encoder zeros by
# up to ±0.05°, as in calibration_robustness.yaml, while the controller, the estimator and
# the validator keep the nominal geometry and are told the bounds. The supervisor holds
# the end-effector when a crossing is not validated.
# 2 bases × 2 ε × 2 ω × 30 samples = 240 runs.
#
#   python -m diagrams.crossing_campaign models/scenarios/campaigns/calibration_validation.yaml \
#       --out out/campaigns/calibration_validation --workers 2
name: calibration_validation
seed: 15
runs: 30
scenario_files: [paper.yaml, paper_torque_limited.yaml]
kinds: [robust]
base_scenario:
  controller: {model_robot: {}, uncertainty: {geometry: 0.0002, encoder_offset: 0.000872665}}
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
  robot.base_joints[0][0]: {uniform: [-0.0592, -0.0588]}
  robot.base_joints[0][1]: {uniform: [-0.0002, 0.0002]}
  robot.base_joints[1][0]: {uniform: [0.0588, 0.0592]}
  robot.base_joints[1][1]: {uniform: [-0.0002, 0.0002]}
  robot.proximal_lengths[0]: {uniform: [0.0898, 0.0902]}
  robot.proximal_lengths[1]: {uniform: [0.0898, 0.0902]}
  robot.distal_lengths[0]: {uniform: [0.0898, 0.0902]}
  robot.distal_lengths[1]: {uniform: [0.0898, 0.0902]}
  sensors.encoder_offsets[0]: {uniform: [-0.000872665, 0.000872665]}   # ±0.05° [rad]
  sensors.encoder_offsets[1]: {uniform: [-0.000872665, 0.000872665]}
