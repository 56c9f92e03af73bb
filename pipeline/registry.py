"""Registries of the pipeline's pluggable parts: disturbances, design methods, section laws and studies.

The core reads these and nothing else of a plug-in: each study under ``studies/`` registers what it adds
when a registry is first looked up (``plants.registry.Registry``'s discovery), and the core's own
disturbances and design methods register the same way.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from plants.params import ConfigError
from plants.registry import Registry, import_subpackages


def _discover() -> None:
    """The core's disturbances, then every study's registrations."""
    importlib.import_module("pipeline.disturbances")
    import_subpackages("studies")()


DISTURBANCES: Registry = Registry("disturbance", discover=_discover)
DESIGNS: Registry = Registry("design", discover=_discover)
SECTION_LAWS: Registry = Registry("section law", discover=_discover)
STUDIES: Registry = Registry("study", discover=_discover)


@dataclass(frozen=True)
class DesignMethod:
    """Which stages a design method runs after the linearization, or the chain it runs instead.

    ``run(study, store, run, ctx)``: a design whose result is not a feedback gain (a study's gait
    optimization) runs its own chain of stages through ``pipeline.orchestration.stage_runner``.
    """

    name: str
    stages: tuple[str, ...]
    needs_cmaes: bool = False
    run: Callable[..., None] | None = None


DESIGNS.add("lqr")(DesignMethod("lqr", ("lqr",)))
DESIGNS.add("cmaes")(DesignMethod("cmaes", ("lqr", "cmaes"), needs_cmaes=True))
# A reduced-order law (controller.sensors): the full-state LQR law of the same inputs, regressed onto the
# sensors, then CMA-ES over the sensors' gains.
DESIGNS.add("regression_cmaes")(DesignMethod("regression_cmaes", ("lqr", "regression", "cmaes"), needs_cmaes=True))


@dataclass(frozen=True)
class Study:
    """A paper's study as a plug-in: which runs are its runs, and what it adds to them.

    Every hook is optional; the core calls each with the validated ``StudyConfig`` (``study``), the run's
    ``StudyRun`` (``run``) or the stage context (``ctx``, with its ``stage`` runner).

    - ``applies(study) -> bool``: this study's runs (at most one study applies to a run).
    - ``validate(study)``: the study's rules, after the core's; raises ``ConfigError``.
    - ``finds_gait``: its ``limit_cycle`` stage finds the inputs u* itself (``controller.nominal`` may be null).
    - ``limit_cycle(ctx) -> Artifact``: the stages that give the gait the controller is designed around,
      in place of the core's fixed point of ``controller.nominal``.
    - ``after_linearize(ctx, lc, lin)``: stages of its own once the step map is linearized.
    - ``report(run, overrides) -> str``: the run's whole HTML report (it may use ``reports.html``'s sections).
    - ``results(run) -> dict``: what the run's ``summary.json`` holds for its sweep index (merged in).
    - ``sweep_tables(jobs) -> str``: the study's tables on a sweep index, from the jobs' results.
    - ``console(run) -> (lines, value)``: what the command line prints of the run, and the value it returns
      (None: the tolerance, where the run has one).
    - ``config_sections``: (group, key) -> dataclass of config sections only this study reads, validated
      when present (``design.gait``, ``evaluation.terrain``).
    """

    name: str
    applies: Callable[[Any], bool]
    validate: Callable[[Any], None] | None = None
    finds_gait: bool = False
    limit_cycle: Callable[..., Any] | None = None
    after_linearize: Callable[..., None] | None = None
    report: Callable[..., str] | None = None
    results: Callable[[Any], dict] | None = None
    sweep_tables: Callable[[list[dict]], str] | None = None
    console: Callable[[Any], tuple[list[str], float | None]] | None = None
    config_sections: dict[tuple[str, str], type] = field(default_factory=dict)


def study_of(config: Any) -> Study | None:
    """The registered study whose runs include ``config`` (a validated ``StudyConfig``), or None."""
    found = [s for s in STUDIES.values() if s.applies(config)]
    if len(found) > 1:
        raise ConfigError(
            f"robot '{config.robot.name}' with design '{config.design.name}' is a run of the studies "
            f"{' and '.join(s.name for s in found)} at once; a run belongs to one study"
        )
    return found[0] if found else None
