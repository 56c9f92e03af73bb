# @package _global_
# The walker study's ground-height table (walker3d/table2) on the walker3d/phase_start_falls model: LQR at input
# weight 0.01, then CMA-ES scored on a new draw each generation and kept to linearly stable gains:
#   legsim -m +experiment=walker3d/table2_phase_start_falls
defaults:
  - /experiment/walker3d/table2
  - /experiment/walker3d/phase_start_falls
  - _self_
design:
  lqr:
    R: 0.01                 # chosen: the study gives no input weight
  cmaes:
    patterns: per_generation  # each generation scored on a new draw common to its candidates; the result the search's mean
    stable_only: true         # only gains under which the designed gait is linearly stable
