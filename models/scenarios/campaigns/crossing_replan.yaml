# The crossing-validation campaign (crossing_validation.yaml: the same 240 runs, seed and
# parameters) with the replan reaction: a crossing found failed is stopped and held as
# there, then attempted once more from where the robot rests, twice slower
# (supervisor.retry_time_scale), with the robust law's blend band at ε = ε_s = 0.1
# (supervisor.retry_epsilon, retry_epsilon_s: the runs planned at 0.02 bounced back for
# want of it) and the gains at ω = 30 rad/s (supervisor.retry_natural_frequency: the runs
# planned at 12 rad/s lag behind the plan and stall at the locus), and the attempt
# validated from the joints. The runs last 3.6 s so that the slowest retry (both legs
# again after a failed first crossing) ends.
#
#   python -m diagrams.crossing_campaign models/scenarios/campaigns/crossing_replan.yaml \
#       --out out/campaigns/crossing_replan --workers 2
name: crossing_replan
seed: 14
runs: 30
scenario_files: [paper.yaml, paper_torque_limited.yaml]
kinds: [robust]
base_scenario:
  supervisor: {validation: true, reaction: replan, retry_time_scale: 2.0, max_retries: 1,
               retry_epsilon: 0.1, retry_epsilon_s: 0.1, retry_natural_frequency: 30.0}
  simulation: {duration: 3.6}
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
