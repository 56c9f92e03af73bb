# The starting gait itself, not optimized: controller.nominal (the hand-designed gait of
# conf/controller/hzd_bezier.yaml) through the same stages as the designed gaits (its cost and
# constraints on the design law, its fixed point, the terrain trials, the efficiency table),
# as a reference beside Nominal, NS_4cm and S_4cm:
#   legsim +experiment=planar_biped/gaits design=hzd_given
defaults:
  - hzd_nominal
  - _self_
name: hzd_given
gait:
  optimize: false
