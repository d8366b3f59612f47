# A second Type 2 return trip for the threshold selection's validation: another crossing
# point S2 = (0.0232, 0.0809) m on the locus (right of the symmetry line, where S is
# left of it), slower crossing speed and a different acceleration along the admissible
# line than the paper's Table 2 trip. Same robot, gains, period and sensors as paper.yaml.
name: second_crossing
trajectory:
  legs:
    - start: [0.02, 0.15]
      end: [0.025, 0.03]
      duration: 0.8
      crossing: {point: [0.02318522, 0.08093853], time: 0.42, half_window: 0.1,
                 velocity: [0.0, -0.28], acceleration_magnitude: 1.2}
    - start: [0.025, 0.03]
      end: [0.02, 0.15]
      duration: 0.8
      crossing: {point: [0.02318522, 0.08093853], time: 0.38, half_window: 0.1,
                 velocity: [0.0, 0.28], acceleration_magnitude: -0.8}
controller:
  kind: robust
  model_scale: {inertia: [1.0, 1.0], mass: 1.0, friction: 1.0}
sensors:
  encoder_counts_per_revolution: 0
  delay_samples: 0
simulation:
  duration: 1.8
