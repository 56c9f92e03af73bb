# @package _global_
# The walker study's LQR designs (its Fig. 6 with LQR): the five families under both disturbances at both
# speeds, 20 jobs, two at a time:  legsim -m +experiment=walker3d/lqr
defaults:
  - override /robot: walker3d
  - override /design: lqr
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
      disturbance: ground_height,lateral_impulse
      robot.params.gait: normal,slow
