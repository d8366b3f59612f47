# Calibration errors: the simulated robot's base joints and link lengths are off by up to
# ±0.2 mm (each coordinate, each length, independently), the encoders' zeros by up to
# ±0.05°, while the controller, the estimator and the planner keep the paper's nominal
# geometry (controller.model_robot: {} is the paper's prototype). The paper's return trip
# A → B → A (two Type 2 crossings), robust computed torque, 2^17-count encoders;
# 100 draws.
#
#   python -m diagrams.campaign models/scenarios/campaigns/calibration_robustness.yaml \
#       --out out/campaigns/calibration_robustness --workers 2
name: calibration_robustness
seed: 2017
runs: 100
base_scenario_file: paper.yaml
base_scenario:
  # the calibration bounds the campaign draws within, declared to the controller (the
  # estimator widens its ambiguity distance to the branch separation they allow)
  controller: {model_robot: {}, uncertainty: {geometry: 0.0002, encoder_offset: 0.000872665}}
  sensors: {encoder_counts_per_revolution: 131072}
kinds: [robust]
random:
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
