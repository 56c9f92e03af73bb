"""The compass gait walker (robot ``compass_gait``): Drake's CompassGait model built as a MultibodyPlant.

``robot``: its parameters, kernels and plants; ``reference``: Drake's own closed-form CompassGait as a
step map, the golden reference of the tests and the benchmark.
"""

from .robot import CompassGait, CompassGaitParams

__all__ = ["CompassGait", "CompassGaitParams"]
