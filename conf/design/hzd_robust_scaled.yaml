# The robust gait S_4cm: the nominal problem plus w sum_j J_j over d in {+-2, +-4 cm}, deviations
# weighted by (tau - tau+) / (tau- - tau+) so late ones (near the next impact) cost more.
defaults:
  - hzd_nominal
  - _self_
name: hzd_robust_scaled
gait:
  robust: scaled
