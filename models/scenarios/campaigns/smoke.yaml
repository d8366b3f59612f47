# A tiny campaign for the tests: the first leg only (A → B, one crossing, 0.7 s), five
# perturbation samples, two values of ε = ε_s, robust and classical computed torque on the
# same samples (5 × 2 × 2 = 20 runs). The classical runs blow up at the crossing: they are
# the failing rows the tests look for.
name: smoke
seed: 11
runs: 5
base_scenario_file: paper.yaml
base_scenario:
  trajectory:
    legs:
      - start: [0.0, 0.15]
        end: [0.0, 0.02]
        duration: 0.7
        crossing: {point: [-0.048, 0.067], time: 0.35, half_window: 0.1,
                   velocity: [0.0, -0.374], acceleration: [2.0, 0.469]}
  simulation: {duration: 0.7}
kinds: [robust, classical]
grid:
  epsilon_both: [0.1, 0.2]
random:
  inertia_scale_1: {uniform: [0.9, 1.1]}
  inertia_scale_2: {uniform: [0.9, 1.1]}
  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.2]}
  encoder_counts_per_revolution: {choices: [131072]}
  delay_samples: {choices: [0, 1]}
