"""Running a study: which stages run in which order, each read from the store or computed once.

A stage is declared by a ``StageDef`` (its name, layout version and the modules whose code it runs) and
run through ``StageContext.stage``, which keys its artifact by exactly its config slice, its upstream
artifacts' keys and that code (``pipeline.store.stage_key``). The core chain is

    limit cycle -> linearize -> LQR (-> regression) (-> CMA-ES) -> evaluate (-> energy) (-> convergence)

A study plug-in (``pipeline.registry.Study``) may give the limit cycle its own stages and add stages after
the linearization; a design method may run a chain of its own (``DesignMethod.run``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from plants import ROBOTS, make_robot
from plants.engines import implementation, make_step_map

from .evaluation import initial_magnitude
from .registry import DESIGNS, DISTURBANCES, Study, study_of
from .schema import StudyConfig
from .sections import section_law
from .stages import (
    check_nominal_within_limits,
    stage_cmaes,
    stage_convergence,
    stage_energy,
    stage_evaluate,
    stage_limit_cycle,
    stage_linearize,
    stage_lqr,
    stage_regression,
)
from .store import Artifact, ArtifactStore, code_digest, stage_key

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class StageDef:
    """A stage as its key sees it: ``version`` (bump when its artifact's layout changes), ``code`` (modules or
    packages whose code, comments and docstrings stripped, enters its key) and ``model`` (the robot's and its
    engine's code enter too: the stages that simulate with no upstream artifact to carry it)."""

    name: str
    version: int
    code: tuple[str, ...]
    model: bool = False


_STAGES = (
    "pipeline.stages",
    "pipeline.limit_cycle",
    "pipeline.evaluation",
    "pipeline.disturbances",
    "pipeline.sections",
)
CORE_STAGES = {
    "limit_cycle": StageDef("limit_cycle", 3, _STAGES, model=True),
    "linearize": StageDef("linearize", 3, _STAGES),
    "lqr": StageDef("lqr", 3, (*_STAGES, "pipeline.design")),
    "regression": StageDef("regression", 2, _STAGES),
    "cmaes": StageDef("cmaes", 3, (*_STAGES, "pipeline.design")),
    "evaluate": StageDef("evaluate", 4, _STAGES),
    "energy": StageDef("energy", 3, _STAGES),
    "convergence": StageDef("convergence", 2, _STAGES),
}


@dataclass
class StudyRun:
    """The artifacts of one run, in stage order, with the config that produced them and the study it is."""

    study: StudyConfig
    artifacts: dict[str, Artifact] = field(default_factory=dict)
    plugin: Study | None = None  # the registered study this run belongs to (None: the core chain alone)

    @property
    def gains_stage(self) -> str:
        return "cmaes" if "cmaes" in self.artifacts else "lqr"


def model_packages(study: StudyConfig) -> tuple[str, ...]:
    """The code a simulation of this study's robot runs: the robot's folder, the engine that runs it and the
    contract both share."""
    robot_cls = ROBOTS[study.robot.name]
    engine_module = implementation(robot_cls, study.engine.name).partition(":")[0]
    return (
        robot_cls.__module__.rpartition(".")[0],
        engine_module,
        "plants.engines",
        "plants.contract",
        "plants.kernel_lib",
        "plants.multibody",
        "plants.params",
    )


class StageContext:
    """What a stage computes with: the study, its store and run, and the robot's step map (built only if some
    stage has to be computed). ``stage`` runs one stage."""

    def __init__(self, study: StudyConfig, store: ArtifactStore, run: StudyRun | None = None):
        self.study, self.store = study, store
        self.run = run if run is not None else StudyRun(study)
        self._step_map = None
        self._eval_step_map = None
        self.build_seconds = 0.0  # generating, compiling or loading the engine (not a stage's work)
        # robot parameters an upstream stage set (a study's gait stage: a low-level law's rest state, say)
        self.param_overrides: dict[str, Any] = {}

    def robot_params(self) -> dict[str, Any]:
        """The robot's parameters as the stages use them: the config's, with the upstream stages' settings."""
        return {**dict(self.study.robot.params), **self.param_overrides}

    def set_params(self, **values) -> None:
        """Set robot parameters that come out of a stage (they enter the kernels' constants, not the code)."""
        self.param_overrides.update(values)
        for sm in {id(m): m for m in (self._step_map, self._eval_step_map) if m is not None}.values():
            for k, v in values.items():
                setattr(sm.robot.params, k, v)

    def eval_engine_settings(self) -> dict[str, Any]:
        """The engine settings of the disturbance bouts: engine.settings with evaluation.engine_settings over them."""
        s = self.study
        return {**dict(s.engine.settings), **dict(s.evaluation.engine_settings.get(s.engine.name, {}))}

    def _build(self, settings: dict[str, Any]):
        s = self.study
        t0 = time.perf_counter()
        step_map = make_step_map(make_robot(s.robot.name, self.robot_params()), s.engine.name, **settings)
        built = time.perf_counter() - t0
        self.build_seconds += built  # += : the bouts' step map may have been built first, in the same stage
        return step_map, built

    @property
    def step_map(self):
        if self._step_map is None:
            self._step_map, built = self._build(dict(self.study.engine.settings))
            log.info("built %s on the %s engine in %.1f s", self.study.robot.name, self.study.engine.name, built)
        return self._step_map

    @property
    def eval_step_map(self):
        """The step map of the disturbance bouts (the study's own unless evaluation.engine_settings changes it)."""
        if not self.study.evaluation.engine_settings.get(self.study.engine.name):
            return self.step_map
        if self._eval_step_map is None:
            self._eval_step_map, _ = self._build(self.eval_engine_settings())
        return self._eval_step_map

    def stage(
        self,
        defn: StageDef,
        config: dict[str, Any],
        upstream: dict[str, Artifact],
        compute: Callable[[str], tuple[Any, dict]],
    ) -> Artifact:
        """The artifact of one stage, read from the store or computed: ``compute(key) -> (table, summary)``. Its
        wall time (without building the engine) goes into the summary; the artifact lands in ``run.artifacts``."""
        up_keys = {k: a.key for k, a in upstream.items()}
        code = defn.code + (model_packages(self.study) if defn.model else ())
        key = stage_key(defn.name, config, up_keys, defn.version, code_digest(code))
        t0 = time.perf_counter()

        def timed():
            build_before = self.build_seconds
            table, summary = compute(key)
            summary["wall_time_s"] = time.perf_counter() - t0 - (self.build_seconds - build_before)
            return table, summary

        art = self.store.get_or_compute(defn.name, key, config, up_keys, timed)
        if art.cached:
            log.info("%s: cached artifact %s (not recomputed)", defn.name, key)
        else:
            log.info("%s: computed artifact %s in %.1f s", defn.name, key, art.summary["wall_time_s"])
        self.run.artifacts[defn.name] = art
        return art


def search_config(s: StudyConfig) -> dict[str, Any]:
    """What a tolerance search reads: the evaluation settings (its first magnitude as the one this disturbance's
    search starts at), the disturbance and the law's limits."""
    skip = (
        "name",
        "energy_levels",
        "energy_magnitudes",
        "convergence_steps",
        "convergence_patterns",
        "holdout_patterns",
        "initial_magnitude_by_disturbance",
        "terrain",
    )
    evaluation = {k: v for k, v in asdict(s.evaluation).items() if k not in skip}
    evaluation["initial_magnitude"] = initial_magnitude(s.evaluation, DISTURBANCES[s.disturbance.name])
    return {
        "evaluation": evaluation,
        "disturbance": s.disturbance.name,
        "limits": s.input_limits,
        "limits_about": s.controller.limits_about,
    }


def model_config(s: StudyConfig) -> dict[str, Any]:
    """The robot and engine as validated: what every simulation of the study runs."""
    return {
        "robot": {"name": s.robot.name, "params": asdict(s.robot_params)},
        "engine": {"name": s.engine.name, "settings": asdict(s.engine_settings)},
    }


def stage_configs(s: StudyConfig) -> dict[str, dict[str, Any]]:
    """Exactly the config each core stage's key hashes (upstream stages enter through their keys)."""
    search = search_config(s)
    return {
        "limit_cycle": {
            **model_config(s),
            "controller": {"inputs": s.controller.inputs, "nominal": s.controller.nominal},
            "limit_cycle": asdict(s.limit_cycle),
        },
        "linearize": {
            "linearize": asdict(s.linearize),
            "inputs": s.controller.inputs,
            "input_scale": s.controller.input_scale,
            "section": s.controller.section,
        },
        "lqr": {"lqr": asdict(s.design.lqr)},
        "regression": {
            "regression": asdict(s.design.regression) if s.design.regression else None,
            "sensors": s.controller.sensors,
            "disturbance": s.disturbance.name,
            "limits": s.input_limits,
            "limits_about": s.controller.limits_about,
            "engine_settings": s.evaluation.engine_settings,
        },
        # no design sees the held-out patterns: they enter the evaluate stage's key only
        "cmaes": {"cmaes": asdict(s.design.cmaes) if s.design.cmaes else None, **search},
        "evaluate": {**search, "holdout_patterns": s.evaluation.holdout_patterns},
        "energy": {"energy_levels": s.evaluation.energy_levels, "energy_magnitudes": s.evaluation.energy_magnitudes},
        "convergence": {
            "convergence_steps": s.evaluation.convergence_steps,
            "convergence_patterns": s.evaluation.convergence_patterns,
        },
    }


def run_study(study: StudyConfig, store: ArtifactStore) -> StudyRun:
    """Run (or read from the store) every stage the study's design method needs."""
    run = StudyRun(study, plugin=study_of(study))
    ctx = StageContext(study, store, run)
    design = DESIGNS[study.design.name]
    if design.run is not None:  # a chain of the design's own (a study's gait optimization)
        design.run(ctx)
        return run
    configs = stage_configs(study)
    # the stages after the limit cycle run the section law's code too (a study's, where it registers one)
    law = type(section_law(study.controller.section)).__module__

    def stage(name, upstream, compute):
        defn = CORE_STAGES[name]
        if name != "limit_cycle":
            defn = replace(defn, code=(*defn.code, law))
        return ctx.stage(defn, configs[name], upstream, compute)

    plugin = run.plugin
    if plugin is not None and plugin.limit_cycle is not None:
        lc = plugin.limit_cycle(ctx)
    else:
        lc = stage("limit_cycle", {}, lambda k: stage_limit_cycle(ctx))
    check_nominal_within_limits(study, lc)
    lin = stage("linearize", {"limit_cycle": lc}, lambda k: stage_linearize(ctx, lc))
    if plugin is not None and plugin.after_linearize is not None:
        plugin.after_linearize(ctx, lc, lin)
    gains = stage("lqr", {"linearize": lin}, lambda k: stage_lqr(ctx, lin))
    if "regression" in design.stages:
        full = gains
        gains = stage("regression", {"lqr": full, "limit_cycle": lc}, lambda k: stage_regression(ctx, lc, full))
    seed = None
    if "cmaes" in design.stages:
        seed = lqr = gains
        gains = stage("cmaes", {"lqr": lqr, "limit_cycle": lc}, lambda k: stage_cmaes(ctx, store, k, lc, lqr, lin))
    ev = stage("evaluate", {"gains": gains, "linearize": lin}, lambda k: stage_evaluate(ctx, lc, lin, gains, seed))
    if study.evaluation.energy_levels > 0 or study.evaluation.energy_magnitudes:
        stage("energy", {"evaluate": ev}, lambda k: stage_energy(ctx, lc, gains, ev))
    if study.evaluation.convergence_steps:
        stage("convergence", {"evaluate": ev}, lambda k: stage_convergence(ctx, lc, gains))
    return run
