# @package _global_
# The compass gait's tolerance of random ground height: 100-step bouts on three patterns, CMA-ES at
# population 8 for 10 generations. Sweep it over design=lqr,cmaes (dvc.yaml's compass_gait stage).
defaults:
  - override /design: cmaes
  - override /evaluation: default
evaluation:
  patterns: 3
design:
  cmaes:
    population: 8
    max_generations: 10
