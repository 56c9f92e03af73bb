# @package _global_
# The walker study's convergence test of the bout length (its Fig. 5): push-off's LQR gain, its tolerance of
# random ground height with bouts of 1 to 500 steps on 5 patterns each:  legsim +experiment=walker3d/convergence
defaults:
  - override /robot: walker3d
  - override /controller: pushoff
  - override /design: lqr
  - override /evaluation: walker3d
evaluation:
  convergence_steps: [1, 2, 5, 10, 20, 50, 100, 200, 500]
  convergence_patterns: 5
