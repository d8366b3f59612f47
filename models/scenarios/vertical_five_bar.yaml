# A five-bar in the vertical plane with real distal links: FiveBar.vertical_prototype()
# (Bordalba, Porta, Ros, IROS 2018: base joints 0.12 m apart, proximal links 0.20 m /
# 1.2093 kg, distal links 0.15 m / 0.8925 kg, 0.5 kg load, gravity along −y, viscous
# friction 0.0176 N·m·s/rad), within its published ±2 N·m actuators.
#
# Locus branch: the distal links FOLDED onto each other. With equal distal lengths
# det A = 0 also when the two elbows coincide, which they can only at E+ = (0.06, 0.1908) m
# (q = 72.54°, 107.46°: proximal links 17.5° from vertical). Every point of the circle of
# radius 0.15 m about E+ inside the working mode's wedge has that same q: there the
# folded distal pair and the load hang from the common elbow as a pendulum, ker A is the
# circle's tangent and the admissible direction is radial. At its lowest point
# S = (0.06, 0.0408) m ker A is horizontal, perpendicular to gravity, and by mirror
# symmetry no wrench acts along it for any vertical acceleration: the planner's line is
# vertical through ẍ_0 = 0 (acceleration_magnitude is along it, positive downwards).
# Crossing it from A = (0.06, 0.10) (inside the circle) to B = (0.06, 0.035) (outside)
# flips the assembly mode (the elbows pass through each other; working mode unchanged).
#
# Why it fits in 2 N·m: the static holding torque at S is 1.06 N·m (each proximal link's
# own weight, 1.2093·9.81·0.11·cos 72.5° = 0.39 N·m, plus half of the 22.4 N hanging from
# the elbow at its 0.2·cos 72.5° = 0.06 m lever arm, 0.67 N·m); along the symmetry line it
# is 0.65 N·m at A, 0.48 at y = 0.08, 1.24 at B, 1.74 at y = 0.02 and 2.3 at y = 0, and above
# 2 N·m from y = 0.135 m up to the stretched branch (y = 0.179 m), which is why the
# stretched-branch swing needed 6.3 N·m. Near S the proximal joints turn 16.7 rad per metre
# of vertical motion (q̇ = 16.7 ẏ), so speed is what costs: the crossing is slow
# (0.05 m/s; at 0.1 m/s the planned peak is 1.95 N·m, at 0.2 m/s 2.9 N·m). Planned peak of
# the robust law on the robot's own model: 1.46 N·m, leaving B (holding plus the upward
# acceleration); crossing torques 1.03 and 1.06 N·m.
#
# Model error: plan, robot and encoders (π is a whole number of counts of an even-count
# encoder) are exactly mirror-symmetric, which keeps the wrench along ker A identically
# zero, so that even the classical CTC would pass. Like any identified robot, the
# controller's model is not exact here: joint 1's inertia is 5% high
# (model_scale.inertia), which breaks the symmetry: the classical CTC then diverges at the
# first crossing, the robust law tracks to 0.07 mm within ±2 N·m (peak 1.46 N·m, the limit
# never clips), and the paper's lumped model (controller.model: lumped, no gravity) sags
# and crosses 47 ms early.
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
      end: [0.06, 0.035]
      duration: 1.0
      crossing: {point: [0.06, 0.04078784], time: 0.5, half_window: 0.02,
                 velocity: [0.0, -0.05], acceleration_magnitude: 0.0}
    - start: [0.06, 0.035]
      end: [0.06, 0.10]
      duration: 1.0
      crossing: {point: [0.06, 0.04078784], time: 0.5, half_window: 0.02,
                 velocity: [0.0, 0.05], acceleration_magnitude: 0.0}
controller:
  kind: robust
  model: full
  epsilon: 0.1
  epsilon_s: 0.1
  model_scale: {inertia: [1.05, 1.0]}
  torque_limit: 2.0
simulation:
  duration: 2.2
