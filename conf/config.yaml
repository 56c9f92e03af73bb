# The default study: the compass gait, its hip-torque once-per-step controller, random ground-height patches,
# LQR refined by a small CMA-ES run, on the compiled engine. Every key is validated against the typed schemas
# (pipeline/schema.py, docs/configuration.md) before any simulation.
defaults:
  - controller: hip_torque   # controller and evaluation before robot: a robot's config may choose its own
  - evaluation: default      #   defaults for them (conf/robot/walker3d.yaml); the command line wins
  - robot: compass_gait
  - disturbance: ground_height
  - design: cmaes
  - engine: compiled
  - executor: local
  - override hydra/launcher: parallel   # multirun jobs in parallel local processes (conf/hydra/launcher)
  - _self_

limit_cycle:
  tolerance: 1.0e-10     # max |P(x) - x| accepted as a fixed point
  max_iterations: 20
  fd_step: 1.0e-6        # central-difference step of the Newton Jacobian

linearize:
  fd_step: 1.0e-5        # central-difference step for A, B, W (state, input and disturbance units)
  halving_tolerance: 1.0e-3   # max relative change of [A B W] when the step is halved

store: ${oc.env:LEGSIM_STORE,artifacts}   # artifact store, relative to the launch folder (shared by runs and sweeps)
report_name: report.html

hydra:
  callbacks:
    validate_sweep:   # a multirun checks every job's config before the first job starts
      _target_: pipeline.callbacks.ValidateSweep
    sweep_index:   # every job writes summary.json; a multirun writes <sweep dir>/index.html
      _target_: pipeline.callbacks.SweepIndex
  job:
    name: legsim         # the run's log file: legsim.log
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
