# The paper's return trip with the actuators saturated at 1 N·m (the planned crossings
# need about 2.5 N·m): a crossing the torque limit can prevent. Used by the
# crossing_validation campaign.
name: paper_torque_limited
controller:
  torque_limit: 1.0
