# The planar biped study's evaluation (spec section 4): each gait from its fixed point on 50
# step terrains and 50 sloped terrains until 10,000 steps or a fall, and the periodic
# efficiency J0 under a constant step change every step. The tolerance search keys above
# are not used by the gait designs.
defaults:
  - default
  - _self_
name: terrain
terrain:
  kinds: [step, sloped]
  n_terrains: 50
  max_steps: 10000
  max_change: 0.04          # m
  min_interval: 0.25        # m (sloped)
  max_interval: 0.75        # m (sloped)
  seed: 0
  efficiency_changes: [0.03, 0.02, 0.0, -0.02, -0.04]   # m per step
  efficiency_increment: 0.005  # m: each change's orbit is followed from the flat one by Newton at every 0.5 cm (chosen)
  efficiency_tolerance: 1.0e-8  # |P(x) - x| of an orbit there (chosen: Newton stalls near 2e-9 on the starting gait's -4 cm orbit)
  replay_csv: null          # e.g. conf/terrain/lab_course.csv
  engine_tolerance: null    # the trials' engine tolerance (null: the engine's own)
