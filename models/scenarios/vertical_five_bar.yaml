# A five-bar in the vertical plane with real distal links: FiveBar.vertical_prototype()
# (Bordalba, Porta, Ros, IROS 2018: base joints 0.12 m apart, proximal links 0.20 m /
# 1.2093 kg, distal links 0.15 m / 0.8925 kg, 0.5 kg load, gravity along −y, viscous
# friction 0.0176 N·m·s/rad). A swing A = (0.06, 0.10) → B = (0.06, 0.32) → A through the
# Type 2 locus at S = (0.06, 0.1786) m on the symmetry line, where the distal links are
# horizontal and aligned: ker A is vertical, so gravity acts along the uncontrollable
# direction and the criterion (no wrench along ker A) fixes the vertical acceleration at
# the crossing to about −11.9 m/s² (the planner computes it: acceleration_magnitude is the
# free horizontal part). The robust law with the full model tracks it; the classical law
# diverges at the locus; the paper's lumped model (controller.model: lumped) loses it.
# Torque: the static holding torque exceeds 2 N·m everywhere within about 5 cm of this
# robot's Type 2 locus, so a rest-to-rest swing through it needs about 6.3 N·m at its
# peak (decelerating above the locus); the published ±2 N·m actuators cannot perform it
# and the output saturates at 6.5 N·m here.
name: vertical_five_bar
robot:
  base_joints: [[0.0, 0.0], [0.12, 0.0]]
  proximal_lengths: [0.2, 0.2]
  distal_lengths: [0.15, 0.15]
  working_mode: [1, -1]
  proximal_inertias: [0.02163253, 0.02163253]   # 7.0e-3 + 1.2093 · 0.11² about the joint
  end_effector_mass: 0.5
  coulomb_friction: [0.0, 0.0]
  friction_offsets: [0.0, 0.0]
  proximal_masses: [1.2093, 1.2093]
  proximal_com_distances: [0.11, 0.11]
  distal_masses: [0.8925, 0.8925]
  distal_com_distances: [0.0746, 0.0746]
  distal_inertias: [0.0023, 0.0023]
  gravity: [0.0, -9.81]
  viscous_friction: [0.0176, 0.0176]
  torque_limit: 2.0
trajectory:
  legs:
    - start: [0.06, 0.10]
      end: [0.06, 0.32]
      duration: 0.8
      crossing: {point: [0.06, 0.17860571], time: 0.24, half_window: 0.02,
                 velocity: [0.0, 0.9], acceleration_magnitude: 0.0}
    - start: [0.06, 0.32]
      end: [0.06, 0.10]
      duration: 0.8
      crossing: {point: [0.06, 0.17860571], time: 0.56, half_window: 0.02,
                 velocity: [0.0, -0.9], acceleration_magnitude: 0.0}
controller:
  kind: robust
  model: full
  epsilon: 0.1
  epsilon_s: 0.1
  torque_limit: 6.5
simulation:
  duration: 1.8
