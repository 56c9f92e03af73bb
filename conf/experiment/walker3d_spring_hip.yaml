# @package _global_
# The 3-D walker with the spring-like hip (spec section 2: the study's low-gain comparison
# model): hip PD 50 N m/rad, 5 N m s/rad instead of 150 and 20 (chosen; the study gives no
# gains; below about 45 N m/rad the gait search from this guess falls).
#   python -m pipeline +experiment=walker3d_spring_hip
defaults:
  - override /robot: walker3d
robot:
  params:
    hip_kp: 50.0
    hip_kd: 5.0
    # the gait with these gains, continued from the high-gain one
    x_guess: [0.11086, -0.23883, -0.08036, 1.3564, -0.06912, 4.76261]
    u_guess: [0.44734, -0.08036, 0.0, 0.0, 38.4816]
