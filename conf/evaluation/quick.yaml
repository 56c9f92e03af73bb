# A small evaluation for tests and tutorials.
name: quick
n_steps: 10
patterns: 1
seed: 0
initial_magnitude: 0.002
growth: 3.0
bisection_tolerance: 0.25
max_magnitude: 1.0
holdout_patterns: 0
