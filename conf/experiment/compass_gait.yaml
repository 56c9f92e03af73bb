# @package _global_
# The compass-gait study behind dvc.yaml's `compass_gait` stage: the default study with the
# study's 100-step bouts, three random patterns, and a larger CMA-ES budget.
defaults:
  - override /design: cmaes
  - override /evaluation: default
evaluation:
  patterns: 3
design:
  cmaes:
    population: 8
    max_generations: 10
