# @package _global_
# The planar biped's gaits designed without the two swing-leg retraction constraints, with the phase origin
# at the gait's theta_min: legsim -m "+experiment=[planar_biped/gaits,planar_biped/no_retraction]"
defaults:                       # alone: the planar biped's Nominal design
  - override /robot: planar_biped
  - override /controller: hzd_bezier
  - override /design: hzd_nominal
  - override /evaluation: terrain
design:
  gait:
    min_retraction: -90.0       # deg: no retraction asked
    max_retraction_rate: 100.0  # no rate asked
robot:
  params:
    phase_start: designed       # tau = 0 at the gait's theta_min
