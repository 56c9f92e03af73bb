# @package _global_
# The walker with a ball trailing toe (double support of 2 DOF, the study's count), the ankle spring at rest at
# the neutral ankle, the swing foot passing through the stance foot a fall, and the lateral impulse an instant
# before the strike:  legsim -m "+experiment=[walker3d/lqr,walker3d/ball_toe]"
defaults:
  - override /robot: walker3d
robot:
  params:
    ankle_rest_angle: 0.0
    trailing_toe: ball
    foot_collision: true
    lateral_impulse_at: before_strike
