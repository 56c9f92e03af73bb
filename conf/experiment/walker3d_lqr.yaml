# @package _global_
# The 3-D walker study's LQR designs for both disturbances at both speeds (spec walker3d.md sections
# 5-7, Fig. 6 with LQR): the five families x ground height, lateral impulse x slow, normal gait.
#   python -m pipeline -m +experiment=walker3d_lqr
# 20 jobs, two at a time; the sweep's index.html has the table beside the study's and the bar chart.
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
