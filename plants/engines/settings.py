"""The engines' settings, declared as data (each engine's config group ``engine=<name>``)."""

from __future__ import annotations

from dataclasses import dataclass

from ..params import Interval, Options, param


@dataclass
class CompiledEngineSettings:
    """Settings of the compiled engine (its config group ``engine=compiled``)."""

    tolerance: float = param(
        1e-10, "", Interval(0, 1, "neither"), "relative and absolute error tolerance of the integrator"
    )
    method: str = param(
        "dop853",
        "",
        Options(("dp5", "dop853")),
        "integrator: dop853 (Dormand-Prince 8(5,3)) or dp5 (Dormand-Prince 5(4))",
    )
    first_step: float = param(
        0.05,
        "s",
        Interval(0, None, "neither"),
        "first integrator step of a walking step (with probe_first_step: of the probe step only)",
    )
    probe_first_step: bool = param(
        True,
        "",
        None,
        "start every walking step with the integrator step size chosen on a probe step from the "
        "robot's guess (fixed when the step map is made, so the step map stays a function)",
    )
    max_step: float = param(
        0.25,
        "s",
        Interval(0, None, "neither"),
        "largest integrator step (guards are checked at step ends, then located on the dense output)",
    )
    min_step: float = param(1e-12, "s", Interval(0, None, "neither"), "a step forced below this is a solver failure")
    max_integrator_steps: int = param(
        100000, "", Interval(1, None), "integrator steps per walking step before it is a solver failure"
    )
    zeno_period: float = param(
        1e-3, "s", Interval(0, None), "a strike sooner than this after the previous one is Zeno (chattering)"
    )
    cache_dir: str | None = param(
        None, "", None, "generated-code cache (default $LEGSIM_CACHE or ~/.cache/legsim/codegen)"
    )


@dataclass
class DrakeEngineSettings:
    """Integrator settings of the Drake engine (its config group ``engine=drake``)."""

    integrator: str = param(
        "runge_kutta5", "", Options(("runge_kutta3", "runge_kutta5")), "Drake's error-controlled integrator"
    )
    accuracy: float = param(
        1e-10, "", Interval(0, 1, "neither"), "integrator target accuracy (set on the integrator and the context)"
    )
    max_step: float = param(0.05, "s", Interval(0, None, "neither"), "largest integrator step")
    min_step: float = param(1e-12, "s", Interval(0, None, "neither"), "a step forced below this is a solver failure")
    max_integrator_steps: int = param(
        200000, "", Interval(1, None), "integrator steps per walking step before it is a solver failure"
    )
