# @package _global_
# The five families' LQR tolerances on a grid of the push-off law's ankle spring (k_ank, theta0), which the study
# does not give: 50 jobs, two at a time:  legsim -m +experiment=walker3d/ankle_spring_grid
defaults:
  - override /robot: walker3d
  - override /design: lqr
  - override /disturbance: ground_height
  - override /evaluation: walker3d
  - override /hydra/launcher: parallel
executor:
  workers: 1
hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      controller: step_width,foot_placement,ankle_roll,pushoff,all_inputs
      robot.params.ankle_rest_angle: 0.0,0.05,0.10,0.125,0.15
      robot.params.ankle_stiffness: 300.0,400.0
