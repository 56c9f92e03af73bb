# @package _global_
# The study's spring-like-hip table (spec walker3d.md section 7: random ground height at the normal speed, the five
# families by LQR and then CMA-ES) on our default model with the spring-like hip (walker3d_spring_hip: hip PD 50 / 5;
# the model we compare on, walker3d_toe_off_checked, has no gait at those gains: docs/walker3d.md). The status
# table's design settings (LQR at R = 0.01, population 30, a new draw each generation, stable gains only) for 80
# generations (chosen for the budget; the study ran 150-300):
#   python -m pipeline -m +experiment=walker3d_spring_hip_table
defaults:
  - walker3d_table2
  - walker3d_spring_hip
  - _self_
design:
  lqr:
    R: 0.01
  cmaes:
    max_generations: 80
    patterns: per_generation
    stable_only: true
