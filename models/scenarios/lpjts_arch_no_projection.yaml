# The respecting arch under the robust law without the wrench projection (σ_s ≡ 1, the σ_p
# blend kept): the torque spikes at the crossing. This is what the projection is for.
name: lpjts_arch_no_projection
mechanism: slotted_five_bar
controller:
  kind: robust
  projection: none
