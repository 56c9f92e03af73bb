# @package _global_
# The compass-gait study behind dvc.yaml's `compass_gait` stage: the default study (100-step
# bouts, three random patterns: evaluation=default, restated here) with CMA-ES at population 8
# for 10 generations (the default design's 12 less two).
defaults:
  - override /design: cmaes
  - override /evaluation: default
evaluation:
  patterns: 3
design:
  cmaes:
    population: 8
    max_generations: 10
