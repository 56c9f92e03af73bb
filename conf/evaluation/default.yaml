# Maximum tolerable disturbance: the largest magnitude survived for n_steps on every pattern,
# found by growing the magnitude until a fall, then bisecting the bracket.
name: default
n_steps: 100              # steps a bout must survive (the study's convergence result)
patterns: 3               # random patterns (common random numbers for every candidate); h is their mean
seed: 0
initial_magnitude: 0.002  # m (or N s): first magnitude tried
growth: 2.0               # magnitude multiplier while no fall
bisection_tolerance: 0.05 # stop when (fail - survive) / fail is at most this
max_magnitude: 1.0        # give up growing beyond this
holdout_patterns: 0       # > 0: the evaluate stage also finds h on this many patterns the design never saw
energy_levels: 0          # > 0: the energy stage, bouts at this many magnitudes from 0 to h (walker3d: 6)
energy_magnitudes: []     # the energy stage at these magnitudes too (e.g. [0.0316]: the study's 2.9 % of the leg)
convergence_steps: []     # bout lengths of the convergence stage (e.g. [1, 5, 20, 100, 500]); empty: no such stage
convergence_patterns: 5   # random patterns per bout length there
