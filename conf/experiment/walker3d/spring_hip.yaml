# @package _global_
# The walker with the spring-like hip, the study's low-gain comparison model: hip PD 50 N m/rad, 5 N m s/rad
# (chosen; the study gives no gains), with the guess of its gait.
defaults:
  - override /robot: walker3d
robot:
  params:
    hip_kp: 50.0
    hip_kd: 5.0
    x_guess: [0.11086, -0.23883, -0.08036, 1.3564, -0.06912, 4.76261]
    u_guess: [0.44734, -0.08036, 0.0, 0.0, 38.4816]
