# The paper's experiment on the independent MultibodyPlant five-bar (SDF, SAP ball
# constraint closing the loop, 1 ms discrete step) instead of the analytic plant the
# controller's equations were derived from. Everything else is models/scenarios/paper.yaml.
name: paper_multibody
simulation:
  plant: multibody
