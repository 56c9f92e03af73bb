# @package _global_
# The name planar_biped/gaits had before the presets were grouped by study.
defaults:
  - /experiment/planar_biped/gaits
