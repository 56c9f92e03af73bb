"""Engines that turn a robot's hybrid-model description into a step map.

``drake``: Drake's Simulator over a LeafSystem whose dynamics come from the MultibodyPlant,
guards as witness functions and the strike as an unrestricted-update event (the reference).
``compiled``: the same model generated from the plant through Drake's symbolic type and
compiled with numba together with a Dormand-Prince loop (the fast engine).
"""
from __future__ import annotations

from ..hybrid import StepMap, WalkingRobot
from ..registry import Registry

ENGINES: Registry = Registry("engine")


def make_step_map(robot: WalkingRobot, engine: str = "compiled", **settings) -> StepMap:
    """The step map of ``robot`` on the named engine; ``settings`` are the engine's options.

    A robot with several contact phases per step (``robot.modal``) runs on the modal forms of
    the engines (``modal``: compiled, ``drake_modal``: the reference).
    """
    if getattr(robot, "modal", False):
        if engine == "compiled":
            from .modal import ModalStepMap

            return ModalStepMap(robot, **settings)
        if engine == "drake":
            from .drake_modal import DrakeModalStepMap

            return DrakeModalStepMap(robot, **settings)
    return ENGINES[engine](robot, **settings)


from . import compiled, drake  # noqa: E402,F401  (register themselves)
