"""Walking robots as Drake MultibodyPlants with their hybrid structure, and the engines that step them."""
from .compass_gait import CompassGait, CompassGaitParams
from .planar_biped import PlanarBiped, PlanarBipedParams
from .walker3d import Walker3d, Walker3dParams
from .registry import ROBOTS
from .hybrid import Guard, Outcome, Point, StepInfo, StepMap, WalkingRobot, check_step_map
from .params import ConfigError

__all__ = [
    "ROBOTS", "CompassGait", "CompassGaitParams", "ConfigError", "Guard", "Outcome", "PlanarBiped",
    "PlanarBipedParams", "Point",
    "StepInfo", "StepMap", "WalkingRobot", "check_step_map", "make_robot",
]


def make_robot(name: str, params: dict | None = None) -> WalkingRobot:
    """The registered robot ``name`` with its parameters validated from ``params``."""
    from .params import from_mapping

    cls = ROBOTS[name]
    return cls(from_mapping(cls.Params, params or {}, "robot"))
