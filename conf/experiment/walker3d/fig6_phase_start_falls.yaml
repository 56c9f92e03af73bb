# @package _global_
# The walker study's Fig. 6 with CMA-ES on the walker3d/phase_start_falls model: the five families by LQR then
# CMA-ES (80 generations) under both disturbances at both speeds, 20 jobs:
#   legsim -m +experiment=walker3d/fig6_phase_start_falls
defaults:
  - /experiment/walker3d/table2_phase_start_falls
  - _self_
design:
  cmaes:
    max_generations: 80     # chosen for the budget (the study ran 150-300)
hydra:
  sweeper:
    params:
      robot.params.gait: normal,slow
      disturbance: ground_height,lateral_impulse
