# @package _global_
# The walker study's spring-like-hip table: the five families by LQR then CMA-ES under ground height at the normal
# speed, on the default model with the spring-like hip (walker3d/spring_hip), 80 generations:
#   legsim -m +experiment=walker3d/table_spring_hip
defaults:
  - /experiment/walker3d/table2
  - /experiment/walker3d/spring_hip
  - _self_
design:
  lqr:
    R: 0.01
  cmaes:
    max_generations: 80
    patterns: per_generation
    stable_only: true
