# @package _global_
# The 3-D walker study's convergence test of the bout length (spec walker3d.md section 6, Fig. 5): the
# push-off family's LQR gain, its maximum tolerable random ground height with bouts of 1 to 500 steps,
# 5 random patterns each, and the energy against the disturbance (Fig. 7) on the way.
#   python -m pipeline +experiment=walker3d_convergence
defaults:
  - override /robot: walker3d
  - override /controller: pushoff
  - override /design: lqr
  - override /evaluation: walker3d
evaluation:
  convergence_steps: [1, 2, 5, 10, 20, 50, 100, 200, 500]
  convergence_patterns: 5
