"""Engines that turn a robot's hybrid-model description into a step map.

``drake``: Drake's Simulator over a LeafSystem whose dynamics come from the MultibodyPlant,
guards as witness functions and the strike as an unrestricted-update event (the reference).
``compiled``: the same model generated from the plant through Drake's symbolic type and
compiled with numba together with a Dormand-Prince loop (the fast engine).

Each engine name has one settings schema and a generic implementation for robots that fit the
generic hybrid model (single support, one strike per step). A robot with a step of several
contact phases registers its own implementation of each engine (``WalkingRobot.engines``); the
factory asks the robot first.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from ..contract import StepMap, WalkingRobot
from ..registry import Registry
from .settings import CompiledEngineSettings, DrakeEngineSettings


@dataclass(frozen=True)
class Engine:
    """An engine name: its settings schema and the generic implementation ("module:class")."""

    name: str
    Settings: type
    generic: str


ENGINES: Registry = Registry("engine")
ENGINES.add("compiled")(Engine("compiled", CompiledEngineSettings, "plants.engines.compiled:CompiledStepMap"))
ENGINES.add("drake")(Engine("drake", DrakeEngineSettings, "plants.engines.drake:DrakeStepMap"))


def _load(path: str) -> type[StepMap]:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def implementation(robot_cls: type[WalkingRobot], engine: str) -> str:
    """The "module:class" that runs ``robot_cls`` on engine ``engine``: the robot's own, else the generic one.
    Raises KeyError naming the engines the robot runs on when it has its own and none of that name."""
    ENGINES[engine]  # an unknown engine name: UnknownNameError with the near miss
    if robot_cls.engines:
        if engine not in robot_cls.engines:
            raise KeyError(
                f"robot '{robot_cls.name}' runs on the engines {', '.join(robot_cls.engines)}, not '{engine}'"
            )
        return robot_cls.engines[engine]
    return ENGINES[engine].generic


def engines_of(robot_cls: type[WalkingRobot]) -> tuple[str, ...]:
    """The engine names ``robot_cls`` runs on."""
    return tuple(robot_cls.engines) if robot_cls.engines else tuple(ENGINES)


def make_step_map(robot: WalkingRobot, engine: str = "compiled", **settings) -> StepMap:
    """The step map of ``robot`` on the named engine; ``settings`` are the engine's options."""
    return _load(implementation(type(robot), engine))(robot, **settings)
