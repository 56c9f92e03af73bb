# @package _global_
# The walker with the spec's falls checked where every phase starts, an ankle spring of 200 N m/rad (under which
# single support starts with its centre of pressure on the foot) and the gait found at integrator tolerance 1e-12
# (the bouts keep evaluation.engine_settings):  legsim -m "+experiment=[walker3d/lqr,walker3d/phase_start_falls]"
defaults:
  - override /robot: walker3d
robot:
  params:
    phase_start_falls: true
    ankle_stiffness: 200.0
engine:
  settings:
    tolerance: 1.0e-12
