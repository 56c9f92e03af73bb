# @package _global_
# The README's status table in one command: the study's ground-height table at the normal speed
# (walker3d_table2: five families, LQR then CMA-ES, population 30, up to 300 generations) on the toe-off-checked
# model (walker3d_toe_off_checked), with the settings the README's table was measured with:
#   python -m pipeline -m +experiment=walker3d_table2_toe_off_checked
# is the same study, stage key for stage key, as
#   python -m pipeline -m "+experiment=[walker3d_table2,walker3d_toe_off_checked]" design.cmaes.patterns=per_generation \
#       design.cmaes.stable_only=true design.lqr.R=0.01
# (tests/test_config.py checks it), so either reads the other's artifacts. 1 h 7 min on 2 cores from an empty store
# (2026-12-22). Sweepable like its parts: robot.params.gait=slow, disturbance=lateral_impulse, controller=..., and
# design.cmaes.cost=graded_h (docs/walker3d.md, "A cost that breaks 1/h's ties").
defaults:
  - walker3d_table2
  - walker3d_toe_off_checked
  - _self_
design:
  lqr:
    R: 0.01                 # chosen: the study gives no input weight; docs/walker3d.md, "3-D walker on the toe-off-checked
                            # model" has every weight we ran (1, 0.1, 0.01, 0.001) and why this one
  cmaes:
    patterns: per_generation  # each generation scored on a new draw common to its candidates; the result the search's mean
    stable_only: true         # only gains under which the designed gait is linearly stable
