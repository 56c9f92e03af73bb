# CMA-ES (pycma, ask/tell) over the gains K, seeded with the LQR gain; cost 1 / h with h the
# maximum tolerable disturbance. A small budget (the study's was population 30 and 150-300
# generations) so that the default study takes about a minute on a laptop.
defaults:
  - lqr
  - _self_
name: cmaes
cmaes:
  population: 8           # the study used 30
  sigma0: 0.5             # initial step, in units of the gain scale below
  scale: null             # per-gain scale; null = |K_lqr| + a floor (scale_floor)
  scale_floor: auto       # mean: 0.1 * mean |K_lqr| for every gain; row_column: 0.1 * sqrt(row mean * column
                          # mean) of |K_lqr|, a floor in each gain's own units (inputs and states of other units);
                          # auto: row_column for a law decided at two sections (section per_input), else mean
  max_generations: 12     # the study ran 150-300
  seed: 1
  tolfun: 0.0             # 0: no stop on a small cost range (h is quantized, equal costs are common)
  tolflatfitness: 10      # generations with all costs equal before stopping (h is quantized by the bisection)
  tolfunhist: 1.0e-12     # stop when the best cost of the last 10+ generations spans less (pycma's default; 0: never)
  patterns: fixed         # fixed: every generation on the evaluation's own patterns; per_generation: a new draw
                          # each generation (common to its candidates), the result the search's mean at the end
  stable_only: false      # true: a gain under which the designed gait is not linearly stable (a closed-loop Floquet
                          # multiplier of modulus >= 1) scores as a fall, unsimulated; false: any gain that survives
  cost: h                 # the cost is 1/h (the study's); graded_h: 1/h with each pattern's h raised, within the
                          # bisection's bracket, by the fraction of the bout its first failing magnitude lasted
