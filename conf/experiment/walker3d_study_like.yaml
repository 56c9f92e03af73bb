# @package _global_
# The 3-D walker with the three model variants under which our LQR ranks the single families as the
# study does (push-off first by at least 2x, both disturbances, both speeds; docs/walker3d.md, measured
# 2026-12-17): the ankle spring at rest at the neutral ankle (walker3d_ankle_neutral's theta0 = 0), the
# trailing toe a ball (double support with the study's 2 DOF), and the swing foot passing through the
# stance foot a fall; and the lateral impulse where the study's heel-strike decision sees it (an instant
# before the impact; it changes nothing under ground height). None of these is the default (the spec's
# joints and falls, our chosen spring and impulse timing); each is a hypothesis about where our model and
# the study's differ, written down with its measurement.
#   python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_study_like]"
#   python -m pipeline -m "+experiment=[walker3d_table2,walker3d_study_like]"
defaults:
  - override /robot: walker3d
robot:
  params:
    ankle_rest_angle: 0.0
    trailing_toe: ball
    foot_collision: true
    lateral_impulse_at: before_strike
