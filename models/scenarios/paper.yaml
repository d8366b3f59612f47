# The paper's experiment (Six et al. 2017, §4): Table 2 return trip A → B → A crossing
# the Type 2 singularity at S twice, robust computed torque at 1 kHz, ε = ε_s = 0.1.
# The B→A crossing velocity is (0, +0.374): Table 2 prints −0.374, an erratum (going up
# from B with −0.374 the leg would cross the Type 2 locus three times; see the README).
# Every key not given here keeps the value of models.config.scenario.Scenario().
name: paper
trajectory:
  legs:
    - start: [0.0, 0.15]
      end: [0.0, 0.02]
      duration: 0.7
      crossing: {point: [-0.048, 0.067], time: 0.35, half_window: 0.1,
                 velocity: [0.0, -0.374], acceleration: [2.0, 0.469]}
    - start: [0.0, 0.02]
      end: [0.0, 0.15]
      duration: 0.7
      crossing: {point: [-0.048, 0.067], time: 0.45, half_window: 0.1,
                 velocity: [0.0, 0.374], acceleration: [1.0, 0.234]}
controller:
  kind: robust          # robust | classical | pd
  natural_frequency: 30.0
  damping_ratio: 1.0
  epsilon: 0.1
  epsilon_s: 0.1
  period: 0.001         # 0 means continuous time (analysis)
  model_scale: {inertia: [1.0, 1.0], mass: 1.0, friction: 1.0}
sensors:
  encoder_counts_per_revolution: 0   # 0 = ideal
  delay_samples: 0
simulation:
  duration: 1.6
