# The respecting arch under the classical computed torque (Jd⁻¹ everywhere, eq. 12): with
# any tracking error the demanded torque grows as 1/ρ at the crossing. The actuation is
# saturated at 5 N·m (a clamp hides the blow-up, the logged demand shows it) and the
# simulation's guard stops the run when the demand exceeds simulation.max_torque_Nm.
name: lpjts_arch_classical
mechanism: slotted_five_bar
controller:
  kind: classical
  torque_limit: 5.0
simulation:
  max_torque_Nm: 1000.0
