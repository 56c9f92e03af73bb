# @package _global_
# A variant of the planar biped study: the three gaits designed without the two swing-leg
# retraction constraints (spec section 3 asks for at least 7 deg of retraction and a
# dimensionless retraction rate at the strike below -0.5; how the study measures the latter is
# not given, and ours - the swing leg's angular rate times sqrt(l/g) - is what the robust
# starting gait lacks). Everything else as in planar_biped_gaits:
#   python -m pipeline -m +experiment=[planar_biped_gaits,planar_biped_no_retraction]
design:
  gait:
    min_retraction: -90.0       # deg: no retraction asked
    max_retraction_rate: 100.0  # no rate asked
