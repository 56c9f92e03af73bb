# @package _global_
# The walker study's reduced-order push-off on the walker3d/phase_start_falls model: the full-state push-off law
# (LQR at input weight 0.01) regressed onto the stance ankle's eversion rate, then CMA-ES over that gain:
#   legsim +experiment=walker3d/reduced_pushoff ["controller.sensors=[step_period,ankle_roll_rate]"]
defaults:
  - /experiment/walker3d/phase_start_falls
  - override /controller: pushoff_reduced
  - override /design: regression_cmaes
  - _self_
design:
  lqr:
    R: 0.01
  cmaes:
    population: 30          # the study's
    max_generations: 30     # chosen for the budget: one gain
    patterns: per_generation
    stable_only: true
