# @package _global_
# Every stage of the default study on tiny budgets (about a minute): checks an installation.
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
