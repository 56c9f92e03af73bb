# @package _global_
# A variant of the planar biped study: the three gaits designed without the two swing-leg
# retraction constraints (spec section 3 asks for at least 7 deg of retraction and a
# dimensionless retraction rate at the strike below -0.5; how the study measures the latter is
# not given, and ours - the swing leg's angular rate times sqrt(l/g) - is what the robust
# starting gait lacks). Everything else as in planar_biped_gaits:
#   python -m pipeline -m +experiment=[planar_biped_gaits,planar_biped_no_retraction]
defaults:                       # alone it is the planar biped's Nominal design (the same groups as planar_biped_gaits)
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
    phase_start: designed       # the phase origin this variant was measured with (docs/planar_biped.md): under the default,
                                # impact, its NS_4cm and S_4cm have no periodic orbit on the PD law and the jobs stop
