# @package _global_
# A stiffer hip for the ball-toe walker (walker3d/ball_toe): hip PD 800 N m/rad, 80 N m s/rad, with the guess of
# its gait. Its push-off offset u* is -178.8 N m: use controller.limits_about=nominal with push-off and all inputs.
defaults:
  - override /robot: walker3d
robot:
  params:
    hip_kp: 800.0
    hip_kd: 80.0
    x_guess: [0.0914430265, 0.595866448, -0.0750130738, 1.2490455, -0.00458888045, 1.72353736]
    u_guess: [0.733031613, -0.0750130738, 0, 0, -178.757086]
