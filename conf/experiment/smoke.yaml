# @package _global_
# Every stage in about a minute: checks an installation (and is what the DVC test runs).
defaults:
  - override /design: cmaes
  - override /evaluation: quick
design:
  cmaes:
    population: 4
    max_generations: 2
    workers: 1
evaluation:
  n_steps: 8
