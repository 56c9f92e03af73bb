# @package _global_
# The walker with the study's wider steps: 0.20 m instead of 0.15 m.
defaults:
  - override /robot: walker3d
robot:
  params:
    target_step_width: 0.20
