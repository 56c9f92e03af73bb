# @package _global_
# How much the LQR tolerances depend on the ankle spring we chose (a measured sensitivity, not the study's
# table): the push-off law's k_ank and theta0 (conf/robot/walker3d.yaml: 400 N m/rad, 0.15 rad) are not
# given by the study (spec walker3d.md section 2). Each pair gets its own limit cycle (the outer search
# meets the same speed and step length) and the five families their LQR gains, against random
# ground-height patches at the normal speed.
#   python -m pipeline -m +experiment=walker3d_ankle_spring        # 50 jobs, two at a time (70 s on 2 cores)
# The grid is where the gait search converges from the config's guess: at 500 N m/rad it does for
# theta0 <= 0.05 rad only, at 400 N m/rad up to 0.15 rad (docs/walker3d.md).
defaults:
  - override /robot: walker3d
  - override /design: lqr
  - override /disturbance: ground_height
  - override /evaluation: walker3d
  - override /hydra/launcher: parallel
executor:
  workers: 1
hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      controller: step_width,foot_placement,ankle_roll,pushoff,all_inputs
      robot.params.ankle_rest_angle: 0.0,0.05,0.10,0.125,0.15
      robot.params.ankle_stiffness: 300.0,400.0
