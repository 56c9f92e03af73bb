# @package _global_
# The planar biped study (spec planar_biped.md): the three gaits Nominal, NS_4cm and S_4cm
# designed by optimization, each walked on 50 step and 50 sloped terrains of up to 10,000
# steps, and the periodic efficiency table. One command runs all three as a sweep:
#   python -m pipeline -m +experiment=planar_biped_gaits
# and the sweep's index.html sets the three side by side with the study's tables.
defaults:
  - override /robot: planar_biped
  - override /controller: hzd_bezier
  - override /design: hzd_nominal
  - override /evaluation: terrain
  - override /hydra/launcher: parallel
engine:
  settings:
    tolerance: 1.0e-10      # the design's central differences need a tight step map
evaluation:
  terrain:
    engine_tolerance: 1.0e-7  # the terrain trials: falls or not, 10,000 steps at a time
executor:
  workers: 1                # one process per job: the launcher runs two jobs at once
hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      design: hzd_nominal,hzd_robust_unscaled,hzd_robust_scaled
