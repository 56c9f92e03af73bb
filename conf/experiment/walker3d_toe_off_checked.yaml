# @package _global_
# The name walker3d/phase_start_falls had before the presets were grouped by study.
defaults:
  - /experiment/walker3d/phase_start_falls
