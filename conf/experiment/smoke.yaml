# @package _global_
# Every stage in about a minute: checks an installation (and is what the DVC test runs).
defaults:
  - override /design: cmaes
  - override /evaluation: quick
  - override /executor: local
design:
  cmaes:
    population: 4
    max_generations: 2
evaluation:
  n_steps: 8
executor:
  workers: 1
