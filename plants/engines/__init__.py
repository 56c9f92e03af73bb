"""Engines that turn a robot's hybrid-model description into a step map.

``drake``: Drake's Simulator over a LeafSystem whose dynamics come from the MultibodyPlant,
guards as witness functions and the strike as an unrestricted-update event (the reference).
"""
from __future__ import annotations

from ..hybrid import StepMap, WalkingRobot
from ..registry import Registry

ENGINES: Registry = Registry("engine")


def make_step_map(robot: WalkingRobot, engine: str = "drake", **settings) -> StepMap:
    """The step map of ``robot`` on the named engine; ``settings`` are the engine's options."""
    if not ENGINES:
        from . import drake  # noqa: F401  (registers itself)
    return ENGINES[engine](robot, **settings)


from . import drake  # noqa: E402,F401
