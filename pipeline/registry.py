"""Registries of the pipeline's pluggable parts: disturbances and design methods."""
from __future__ import annotations

from dataclasses import dataclass

from plants.registry import Registry

DISTURBANCES: Registry = Registry("disturbance")
DESIGNS: Registry = Registry("design")


@dataclass(frozen=True)
class DesignMethod:
    """Which stages a design method runs after the linearization."""

    name: str
    stages: tuple[str, ...]
    needs_cmaes: bool = False
    gait: bool = False  # a gait optimization (pipeline/gait_design.py) instead of the feedback-gain chain


DESIGNS.add("lqr")(DesignMethod("lqr", ("lqr",)))
DESIGNS.add("cmaes")(DesignMethod("cmaes", ("lqr", "cmaes"), needs_cmaes=True))
# A reduced-order law (controller.sensors): the full-state LQR law of the same inputs, regressed onto the
# sensors, then CMA-ES over the sensors' gains.
DESIGNS.add("regression_cmaes")(DesignMethod("regression_cmaes", ("lqr", "regression", "cmaes"), needs_cmaes=True))
# Virtual-constraint gaits (the planar biped study): the gait is the design, evaluated on terrains.
for _name in ("hzd_nominal", "hzd_robust_scaled", "hzd_robust_unscaled", "hzd_given"):
    DESIGNS.add(_name)(DesignMethod(_name, ("gait_design", "limit_cycle", "terrain_evaluation", "efficiency"), gait=True))

# The disturbances register themselves where they are defined; importing the registry fills it.
from . import disturbances as _disturbances  # noqa: E402,F401
