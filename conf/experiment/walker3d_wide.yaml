# @package _global_
# The 3-D walker with the study's wider steps: 0.20 m instead of 0.15 m (spec section 1).
#   python -m pipeline +experiment=walker3d_wide    (or robot=walker3d robot.params.target_step_width=0.20)
defaults:
  - override /robot: walker3d
robot:
  params:
    target_step_width: 0.20
