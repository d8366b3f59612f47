# The tests' bounce-back: the paper's return trip with ε = ε_s = 0.02 under a 10-20 % model
# error and 2^17-count encoders with one sample of delay; the second crossing bounces back
# and the crossing validator finds it. The tests set supervisor.reaction.
name: bounce
controller: {epsilon: 0.02, epsilon_s: 0.02,
             model_scale: {inertia: [1.1, 1.1], mass: 0.9, friction: 0.8}}
sensors: {encoder_counts_per_revolution: 131072, delay_samples: 1}
supervisor: {validation: true, reaction: hold}
