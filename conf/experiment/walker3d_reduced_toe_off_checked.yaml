# @package _global_
# The study's reduced-order push-off (spec walker3d.md sections 4 and 7: the one-gain law on the stance ankle's
# eversion rate, its regression's RMS error about 19.5 %, 1.8 % of the leg after CMA-ES) on the model we compare on:
# regression on the full-state push-off law (LQR at R = 0.01, the status table's), then CMA-ES as the table's (a new
# draw each generation, stable gains only, population 30) for 30 generations (chosen for the budget: one gain).
#   python -m pipeline +experiment=walker3d_reduced_toe_off_checked
#   python -m pipeline +experiment=walker3d_reduced_toe_off_checked "controller.sensors=[step_period,ankle_roll_rate]"
# It is, stage key for stage key (tests/test_config.py), the reduced-order commands of dvc.yaml's
# walker3d_figures_toe_off_checked before this preset; 77-97 s each on 2 cores (2026-12-23). docs/walker3d.md, "The
# study's other figures on this model", has what they gave.
defaults:
  - walker3d_toe_off_checked
  - override /controller: pushoff_reduced
  - override /design: regression_cmaes
  - _self_
design:
  lqr:
    R: 0.01
  cmaes:
    population: 30          # the study's
    max_generations: 30
    patterns: per_generation
    stable_only: true
