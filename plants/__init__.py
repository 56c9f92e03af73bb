"""Walking robots as Drake MultibodyPlants with their hybrid structure, and the engines that step them.

The contract every robot and engine shares is ``plants.contract``; each robot is a folder
(``plants/<robot>/``) that registers itself in ``ROBOTS`` when first looked up.
"""

from .contract import Guard, Outcome, Point, RecordsSteps, StepInfo, StepMap, WalkingRobot, check_step_map
from .params import ConfigError
from .registry import ROBOTS

__all__ = [
    "ROBOTS",
    "ConfigError",
    "Guard",
    "Outcome",
    "Point",
    "RecordsSteps",
    "StepInfo",
    "StepMap",
    "WalkingRobot",
    "check_step_map",
    "make_robot",
]


def make_robot(name: str, params: dict | None = None) -> WalkingRobot:
    """The registered robot ``name`` with its parameters validated from ``params``."""
    from .params import from_mapping

    cls = ROBOTS[name]
    return cls(from_mapping(cls.Params, params or {}, "robot"))
