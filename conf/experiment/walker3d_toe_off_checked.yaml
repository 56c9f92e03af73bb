# @package _global_
# The 3-D walker with the spec's falls checked where every phase starts (robot.params.phase_start_falls), and an
# ankle spring under which the gait's single support starts with its centre of pressure on the foot: with our
# default spring (400 N m/rad) the new stance foot's toe carries 7.3 N of 374 N at toe-off on the normal cycle,
# and with the check the bouts end there, the stance foot tipping onto its heel; with 200 N m/rad it carries
# 118.5 N of 433 N (docs/walker3d.md, "3-D walker: the model and its gaits", measured 2026-12-18). The stiffness is chosen
# for that margin (the spec gives none), the one other value tried, before any tolerance was measured with it.
# The gait search, the fixed point and the linearization integrate at 1e-12, not 1e-10: at 1e-10 the step map's own
# noise here is about 1e-10 (a 1e-14 change of the state moves its output by up to 9.8e-11 on the slow gait's guess),
# and the slow gait's search stopped at 2.7e-10 > limit_cycle.tolerance; at 1e-12 it reaches 6.1e-13 (2026-12-21).
# The bouts keep evaluation.engine_settings.
#   python -m pipeline -m "+experiment=[walker3d_lqr,walker3d_toe_off_checked]"
#   python -m pipeline -m "+experiment=[walker3d_table2,walker3d_toe_off_checked]" design.cmaes.patterns=per_generation \
#       design.cmaes.max_generations=80 design.cmaes.stable_only=true controller=foot_placement,pushoff
defaults:
  - override /robot: walker3d
robot:
  params:
    phase_start_falls: true
    ankle_stiffness: 200.0
engine:
  settings:
    tolerance: 1.0e-12
