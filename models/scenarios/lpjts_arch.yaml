# Slotted five-bar (LPJTS case): the arch through the pivot A3 = (0, 0.13) m that respects
# the criterion θ̈(t_s) = 0, under the LPJTS-robust computed torque (Six et al. 2017,
# eqs. 40-43, 46-48, wrench projection as eqs. 49-52). θ from a slot encoder.
# Run: python -m diagrams.run --scenario models/scenarios/lpjts_arch.yaml --out out/lpjts
name: lpjts_arch
mechanism: slotted_five_bar
trajectory:
  start_angle: -1.0471975511965976   # -60 deg
  end_angle: 1.0471975511965976      # +60 deg
  start_offset: 0.03                 # ρ0 [m]
  end_offset: -0.03                  # ρf [m]
  duration: 0.6
  crossing_time: 0.3
  half_window: 0.05
  crossing_angular_acceleration: 0.0 # θ̈ on the crossing window: the criterion holds
controller:
  kind: robust
  epsilon_p: 0.005                   # on 1/κ(Jd) = |ρ| [m]
  epsilon_s: 0.005
  projection: paper
  period: 0.001
simulation:
  duration: 0.8
