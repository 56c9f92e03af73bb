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


DESIGNS.add("lqr")(DesignMethod("lqr", ("lqr",)))
DESIGNS.add("cmaes")(DesignMethod("cmaes", ("lqr", "cmaes"), needs_cmaes=True))
