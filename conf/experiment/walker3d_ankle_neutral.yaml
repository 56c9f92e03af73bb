# @package _global_
# The 3-D walker with its ankle spring at rest at the neutral ankle (theta0 = 0: no push-off torque from
# the spring while the sole is square to the leg) instead of the default 0.15 rad of plantarflexion
# (spec walker3d.md section 2 leaves k_ank and theta0 to us). A measured variant (docs/walker3d.md):
#   python -m pipeline -m "+experiment=[walker3d_table2,walker3d_ankle_neutral]"
#   python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_ankle_neutral]"
defaults:
  - override /robot: walker3d
robot:
  params:
    ankle_rest_angle: 0.0
