# The same arch with θ̈ = 10 rad/s² on the crossing window: it violates the LPJTS criterion
# (the classical inverse dynamics diverges as 1/(t − t_s)). The robust law still crosses
# with bounded torque; metrics.json says how much tracking it lost.
name: lpjts_arch_violating
mechanism: slotted_five_bar
trajectory:
  crossing_angular_acceleration: 10.0
  violating: true
controller:
  kind: robust
  projection: paper
