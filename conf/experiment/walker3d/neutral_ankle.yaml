# @package _global_
# The walker with its ankle spring at rest at the neutral ankle (theta0 = 0) instead of 0.15 rad of plantarflexion.
defaults:
  - override /robot: walker3d
robot:
  params:
    ankle_rest_angle: 0.0
