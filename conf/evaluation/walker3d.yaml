# The 3-D walker's maximum tolerable disturbance (spec section 6): the largest magnitude survived for 100 steps,
# grown from initial_magnitude until a fall, then bisected. The bouts run on DP5 at tolerance 5e-7 (a step-map
# error under 1e-6: benchmarks/steps_per_second.py --robot walker3d); the limit cycle and the linearization keep
# engine.settings.
defaults:
  - default
  - _self_
name: walker3d
n_steps: 100              # the study's
patterns: 1               # chosen: one random pattern per evaluation, as we read the study (a pattern per bout)
initial_magnitude: 0.004  # m (or N s); chosen: the study's tolerances are 0.1-8 % of the leg length
initial_magnitude_by_disturbance:  # chosen: where the random disturbances' searches start, on the grid 0.004 * 2^k
  ground_height: 0.032    # m, 0.004 * 2^3      (so a search tries what one from 0.004 tries from its first fall on)
  lateral_impulse: 0.512  # N s, 0.004 * 2^7
bisection_tolerance: 0.05
holdout_patterns: 20      # chosen: the evaluate stage's second figure, h on 20 patterns no design saw (7 s a gain)
energy_levels: 6          # the energy stage: bouts at 6 magnitudes from 0 to h (the study's Fig. 7)
max_magnitude: 100.0      # m or N s (a cap only: the growth stops at the first fall)
engine_settings:           # the bouts' engine, per engine name (engine=drake keeps its own settings)
  compiled:
    method: dp5
    tolerance: 5.0e-7
