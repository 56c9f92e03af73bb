# The robust gait NS_4cm: as hzd_robust_scaled without the phase weight.
defaults:
  - hzd_nominal
  - _self_
name: hzd_robust_unscaled
gait:
  robust: unscaled
