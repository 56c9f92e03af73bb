"""Kim & Collins' 3-D walker (robot ``walker3d``): one Drake tree whose contact phases are constraints.

``model``: the MultibodyPlant tree, its coordinates and points; ``robot``: the parameters, the phases of a
step, the low-level laws and the kernels; ``engine`` and ``engine_loop``: the compiled multi-phase engine;
``drake_engine``: the Drake reference engine of the same model. The robot registers both engines
(``Walker3d.engines``).
"""

from .robot import Walker3d, Walker3dParams

__all__ = ["Walker3d", "Walker3dParams"]
