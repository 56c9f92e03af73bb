# The reduced-order push-off law's design (docs/studies/walker3d.md section 4): the full-state LQR law of the
# same inputs is run on disturbed bouts, its commands are regressed (least squares) onto the sensors the
# controller lists (controller.sensors), and CMA-ES then refines those few gains (cost 1/h, seeded with
# the regression). Needs a controller with sensors, e.g. controller=pushoff_reduced.
defaults:
  - cmaes
  - _self_
name: regression_cmaes
regression:
  magnitude: 0.003          # chosen: m of ground-height range (or N s) of the sampled bouts (about half the
                            # full-state push-off law's tolerance)
  patterns: 5
  n_steps: 100
  seed: 7                   # a pattern set apart from the evaluation's (seed 0)
