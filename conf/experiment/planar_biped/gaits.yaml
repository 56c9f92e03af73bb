# @package _global_
# The planar biped study's three gaits (Nominal, NS_4cm, S_4cm) designed, each walked on 50 step and 50
# sloped terrains of up to 10,000 steps, and the periodic efficiency table; a three-job sweep whose
# index.html sets them beside the study's tables:  legsim -m +experiment=planar_biped/gaits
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
    engine_tolerance: 1.0e-7  # the terrain trials: a fall or not over 10,000 steps
executor:
  workers: 1                # one process per job: the launcher runs two jobs at once
hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      design: hzd_nominal,hzd_robust_unscaled,hzd_robust_scaled
