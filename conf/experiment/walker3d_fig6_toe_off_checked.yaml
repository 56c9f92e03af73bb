# @package _global_
# The study's Fig. 6 with CMA-ES, on the model we compare on: the five families by LQR and then CMA-ES, under random
# ground height and the random lateral impulse, at the normal and the slow speed (20 jobs); so also the study's
# lateral-impulse figures (push-off about 6.3 N s, foot placement about 2.6) and its claim that the ranking holds
# at the slow speed and for both disturbances (spec walker3d.md section 7). One command:
#   python -m pipeline -m +experiment=walker3d_fig6_toe_off_checked
# It is the status table's preset (walker3d_table2_toe_off_checked: R = 0.01 seeds, population 30, a new draw each
# generation, stable gains only) at 80 generations, not the study's 150-300: stage key for stage key
# (tests/test_config.py) session 27's four sweeps of docs/walker3d.md ("All five families from the R = 0.01 seeds,
# both speeds, both disturbances", which has their figures), so from the same store it reads their artifacts:
#   python -m pipeline -m +experiment=walker3d_table2_toe_off_checked design.cmaes.max_generations=80 \
#       robot.params.gait=normal|slow disturbance=ground_height|lateral_impulse
# Those took 18 min 53 s and 18 min 5 s under ground height (normal, slow) and 32 min 48 s and 33 min 39 s under
# the lateral impulse on 2 cores (sessions 27 and 28, 2026-12-22/23, each computing all five families): 1 h 43 min
# in all; the preset itself has not been run as one sweep. The sweep's index.html has a panel of its bar chart per speed and disturbance.
defaults:
  - walker3d_table2_toe_off_checked
  - _self_
design:
  cmaes:
    max_generations: 80     # chosen for the budget (the study ran 150-300); the ground-height table at the normal
                            # speed for 300 is walker3d_table2_toe_off_checked
hydra:
  sweeper:
    params:
      robot.params.gait: normal,slow
      disturbance: ground_height,lateral_impulse
