"""A MARLO-like planar five-link biped with virtual-constraint control (robot ``planar_biped``).

``robot``: its parameters, plants and the virtual-constraint law's kernels; ``bezier``: the Bernstein basis
the law's Bezier outputs are built on.
"""

from .robot import PlanarBiped, PlanarBipedParams

__all__ = ["PlanarBiped", "PlanarBipedParams"]
