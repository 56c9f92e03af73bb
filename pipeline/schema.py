"""Typed schemas for every config group, and the validation of a composed config.

``validate(cfg)`` runs before any simulation: it builds one dataclass per group from the
composed Hydra config, checks every key and value against the declared constraints
(naming the key, the value given, the allowed values and the nearest valid name) and
checks that the groups fit together (a controller's inputs exist on the robot, ...).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from plants import ROBOTS, ConfigError
from plants.engines import ENGINES, engines_of
from plants.params import Interval, Options, from_mapping, param

from .evaluation import GENERATION_PATTERN_BASE
from .paths import CONF_DIR
from .registry import DESIGNS, DISTURBANCES, SECTION_LAWS, STUDIES, study_of


@dataclass
class RobotConfig:
    name: str = param("compass_gait", "", None, "a registered robot")
    params: dict = param({}, "", None, "the robot's parameters (its Params dataclass)")


@dataclass
class ControllerConfig:
    name: str = param("hip_torque", "", None, "the controller family")
    robot: str | None = param(None, "", None, "the robot this family is for (null: any)")
    inputs: list[str] | str = param([], "", None, "once-per-step inputs, from the robot's input_names, or 'all'")
    nominal: list[float] | None = param(
        [],
        "",
        None,
        "u*, one per input (input units); null: the limit cycle's (where a study's gait search sets the inputs)",
    )
    limits: list = param(
        [-1e9, 1e9], "", None, "[low, high] clip of every commanded input, or one [low, high] per input"
    )
    limits_about: str = param(
        "absolute",
        "",
        Options(("absolute", "nominal")),
        "what controller.limits are measured from: absolute, the input's own values; nominal, "
        "offsets from the gait's u* (a gait whose u* the limit cycle moves keeps its margins)",
    )
    input_scale: list[float] | None = param(
        None,
        "",
        Interval(0, None, "neither"),
        "typical size of each input (input units): LQR's R is divided by its square (null: 1 for every input)",
    )
    section: str = param(
        "post_impact",
        "",
        None,
        "where the inputs are decided: one of the robot's Poincare sections (WalkingRobot.sections)",
    )
    sensors: list[str] | None = param(
        None,
        "",
        None,
        "the section states the law reads (K is zero elsewhere; null: all, "
        "full-state feedback); a reduced law needs design=regression_cmaes",
    )


@dataclass
class DisturbanceConfig:
    name: str = param("ground_height", "", None, "a registered disturbance")


@dataclass
class LqrConfig:
    Q: float | list[float] = param(1.0, "", Interval(0, None), "state weight: scalar or diagonal")
    R: float | list[float] = param(1.0, "", Interval(0, None, "neither"), "input weight: scalar or diagonal")


@dataclass
class CmaesConfig:
    population: int = param(8, "", Interval(2, None), "candidates per generation")
    sigma0: float = param(0.5, "", Interval(0, None, "neither"), "initial step in gain-scale units")
    scale: list[float] | None = param(None, "", Interval(0, None, "neither"), "per-gain scale (null: from K_lqr)")
    scale_floor: str = param(
        "auto",
        "",
        Options(("auto", "mean", "row_column")),
        "the floor added to |K_lqr| in the gain scale: mean, 0.1 mean |K_lqr|; row_column, 0.1 sqrt(row mean x "
        "column mean), for gains of mixed units; auto: row_column for a law decided at several sections, else mean",
    )
    max_generations: int = param(12, "", Interval(1, None), "generation cap")
    seed: int = param(1, "", Interval(0, None), "CMA-ES random seed")
    tolfun: float = param(0.0, "", Interval(0, None), "stop when the cost range falls below this (0: never)")
    tolflatfitness: int = param(
        10, "", Interval(1, None), "generations tolerated with a flat cost (h is quantized by the bisection)"
    )
    tolfunhist: float = param(
        1e-12,
        "",
        Interval(0, None),
        "stop when the best cost of the last 10+ generations spans less "
        "(pycma's default 1e-12; 0: never; with a quantized h a flat history is common)",
    )
    patterns: str = param(
        "fixed",
        "",
        Options(("fixed", "per_generation")),
        "what candidates are scored on: fixed, the evaluation's own patterns (the result: the best candidate); "
        "per_generation, a new draw each generation, common to its candidates (the result: the search's mean)",
    )
    cost: str = param(
        "h",
        "",
        Options(("h", "graded_h")),
        "the cost is 1/x of: h, the mean maximum tolerable disturbance (the study's); graded_h, h raised within its "
        "bisection bracket by how far the failing bout got (breaks ties of h); reported tolerances are h either way",
    )
    stable_only: bool = param(
        False,
        "",
        None,
        "true: a gain under which the designed gait is not linearly stable (a closed-loop multiplier of modulus "
        ">= 1) scores as a fall, unsimulated (it would walk another gait); false: any gain that survives counts",
    )


@dataclass
class RegressionConfig:
    """The reduced-order law's first design: least squares of the full-state law's command on the sensors."""

    magnitude: float = param(
        0.02, "", Interval(0, None, "neither"), "disturbance magnitude of the sampled bouts (m or N s)"
    )
    patterns: int = param(5, "", Interval(1, None), "random patterns (bouts) sampled")
    n_steps: int = param(100, "steps", Interval(1, None), "steps per sampled bout")
    seed: int = param(7, "", Interval(0, None), "seed of the sampled patterns (apart from the evaluation's)")


@dataclass
class DesignConfig:
    name: str = param("lqr", "", None, "a registered design method")
    lqr: LqrConfig = dataclasses.field(default_factory=LqrConfig)
    cmaes: CmaesConfig | None = None
    regression: RegressionConfig | None = None
    gait: dict | None = param(None, "", None, "a study's gait design (its schema: Study.config_sections)")


@dataclass
class EvaluationConfig:
    name: str = param("default", "", None, "name of the preset")
    n_steps: int = param(100, "steps", Interval(1, None), "steps a bout must survive")
    patterns: int = param(3, "", Interval(1, None), "random patterns (common random numbers); h is their mean")
    seed: int = param(0, "", Interval(0, None), "seed of the disturbance patterns")
    initial_magnitude: float = param(0.002, "", Interval(0, None, "neither"), "first magnitude tried")
    initial_magnitude_by_disturbance: dict = param(
        {},
        "",
        None,
        "per disturbance name, the first magnitude tried in place of initial_magnitude (units differ: m, N s), "
        "e.g. {lateral_impulse: 0.512}",
    )
    growth: float = param(2.0, "", Interval(1, None, "neither"), "magnitude multiplier while no fall")
    bisection_tolerance: float = param(
        0.05,
        "",
        Interval(0, 1, "neither"),
        "relative width of the final bracket: stop when (fail - survive) <= this x fail",
    )
    max_magnitude: float = param(1.0, "", Interval(0, None, "neither"), "largest magnitude tried")
    holdout_patterns: int = param(
        0,
        "",
        Interval(0, None),
        "the evaluate stage also finds the tolerance on this many random patterns no design saw (indices after the "
        "evaluation's own; 0: none)",
    )
    convergence_steps: list[int] = param(
        [],
        "steps",
        None,
        "the convergence stage: the tolerance search repeated with "
        "each of these bout lengths (the study's 1 to 500; empty: no such stage)",
    )
    convergence_patterns: int = param(
        5, "", Interval(1, None), "random patterns per bout length in the convergence stage"
    )
    energy_levels: int = param(
        0,
        "",
        Interval(0, None),
        "the energy stage: bouts at this many magnitudes from 0 to the "
        "tolerance h, work per step by joint, speed, steps without heel rise (0: no such stage)",
    )
    energy_magnitudes: list[float] = param(
        [],
        "",
        Interval(0, None),
        "the energy stage: bouts at these magnitudes too (the "
        "disturbance's unit, m or N s; a bout may fall there), e.g. the study's work per "
        "step at 2.9 % of the 1.09 m leg: [0.0316]",
    )
    engine_settings: dict = param(
        {},
        "",
        None,
        "per engine name, the bouts' settings over engine.settings (the limit cycle and linearization keep "
        "engine.settings), e.g. {compiled: {method: dp5, tolerance: 3.0e-7}}",
    )
    terrain: dict | None = param(
        None,
        "",
        None,
        "a study's terrain evaluation (its schema: Study.config_sections; conf/evaluation/terrain.yaml)",
    )


@dataclass
class ExecutorConfig:
    name: str = param("local", "", Options(("local", "dask")), "where a CMA-ES generation is evaluated")
    workers: int = param(
        2, "", Interval(1, None), "local: worker processes (1 = in this process); a gait design's threads"
    )
    address: str | None = param(None, "", None, "dask: scheduler address; null starts a LocalCluster")
    n_workers: int = param(2, "", Interval(1, None), "dask LocalCluster: worker processes")
    threads_per_worker: int = param(1, "", Interval(1, None), "dask LocalCluster: threads per worker")
    retries: int = param(2, "", Interval(0, None), "dask: re-runs of a task whose worker died")


@dataclass
class EngineConfig:
    name: str = param("drake", "", None, "a registered engine")
    settings: dict = param({}, "", None, "the engine's settings (its Settings dataclass)")


@dataclass
class LimitCycleConfig:
    tolerance: float = param(1e-10, "", Interval(0, None, "neither"), "accepted max |P(x) - x|")
    max_iterations: int = param(20, "", Interval(1, None), "Newton iterations")
    fd_step: float = param(1e-6, "", Interval(0, None, "neither"), "Newton Jacobian step")


@dataclass
class LinearizeConfig:
    fd_step: float = param(1e-5, "", Interval(0, None, "neither"), "central-difference step")
    halving_tolerance: float = param(
        1e-3, "", Interval(0, None, "neither"), "max relative change when halving the step"
    )


@dataclass
class StudyConfig:
    """The whole composed config, one field per group plus the stage settings."""

    robot: RobotConfig
    controller: ControllerConfig
    disturbance: DisturbanceConfig
    design: DesignConfig
    evaluation: EvaluationConfig
    engine: EngineConfig
    executor: ExecutorConfig
    limit_cycle: LimitCycleConfig
    linearize: LinearizeConfig
    store: str = param("artifacts", "", None, "artifact store folder")
    report_name: str = param("report.html", "", None, "file name of the HTML report in the run folder")
    # Resolved, validated sub-configs (filled by validate):
    robot_params: Any = None
    engine_settings: Any = None
    robot_inputs: tuple[str, ...] = ()  # the robot's input_names (they may depend on its params)
    state_names: tuple[str, ...] = ()  # the robot's section state at the controller's section
    input_limits: list = field(default_factory=list)  # (low, high) per controlled input, from controller.limits


def _controller_robot(option: str) -> str | None:
    import yaml

    return (yaml.safe_load((CONF_DIR / "controller" / f"{option}.yaml").read_text()) or {}).get("robot")


def group_options(group: str) -> list[str]:
    """The options of config group ``group``, those in subfolders by their path (``<study>/<preset>``)."""
    folder = CONF_DIR / group
    return sorted(p.relative_to(folder).with_suffix("").as_posix() for p in folder.rglob("*.yaml"))


def _check_name(group: str, name: str, registry) -> None:
    if name not in registry:
        from plants.registry import UnknownNameError

        raise ConfigError(f"{group}.name: {UnknownNameError(group, name, list(registry))}")


def _diag(value: float | list[float], n: int, key: str) -> list[float]:
    if isinstance(value, list):
        if len(value) != n:
            raise ConfigError(
                f"'{key}' must have {n} entries (one per {'state' if key.endswith('Q') else 'input'}), got "
                f"{len(value)}: {value}"
            )
        return value
    return [float(value)] * n


def _input_limits(limits: list, inputs: list[str]) -> list[tuple[float, float]]:
    """[low, high] for every input, or one [low, high] per input -> one (low, high) per input."""

    def pair(v, where):
        if not (
            isinstance(v, (list, tuple)) and len(v) == 2 and all(isinstance(e, (int, float)) for e in v) and v[0] < v[1]
        ):
            raise ConfigError(f"'controller.limits'{where} must be [low, high] with low < high, got {v}")
        return float(v[0]), float(v[1])

    if limits and all(isinstance(e, (list, tuple)) for e in limits):
        if len(limits) != len(inputs):
            raise ConfigError(
                f"'controller.limits' has {len(limits)} [low, high] pairs; it needs one per input "
                f"({', '.join(inputs)}) or a single [low, high] for all"
            )
        return [pair(v, f" for '{n}'") for v, n in zip(limits, inputs)]
    return [pair(limits, "")] * len(inputs)


def _check_initial_magnitudes(ev: EvaluationConfig) -> None:
    """Each disturbance's first magnitude: a known disturbance, a positive number, at most max_magnitude (a search
    that starts above its cap tries nothing and would report no failure)."""
    starts = ev.initial_magnitude_by_disturbance
    if not isinstance(starts, dict):
        raise ConfigError(
            "'evaluation.initial_magnitude_by_disturbance' maps disturbance names to magnitudes, e.g. "
            f"{{lateral_impulse: 0.512}}; got {starts!r}"
        )
    bad = [k for k in starts if k not in DISTURBANCES]
    if bad:
        raise ConfigError(
            f"'evaluation.initial_magnitude_by_disturbance' is keyed by disturbance name "
            f"({', '.join(DISTURBANCES)}), got {', '.join(map(str, bad))}"
        )
    for where, m in [
        ("initial_magnitude", ev.initial_magnitude),
        *((f"initial_magnitude_by_disturbance.{k}", v) for k, v in starts.items()),
    ]:
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0.0 < m <= ev.max_magnitude:
            raise ConfigError(
                f"'evaluation.{where}' must be a number in (0, evaluation.max_magnitude = "
                f"{ev.max_magnitude}], got {m!r}"
            )
    ev.initial_magnitude_by_disturbance = {k: float(v) for k, v in starts.items()}


def validate(cfg: Any) -> StudyConfig:
    """Validate a composed config (a DictConfig or a plain mapping) into a ``StudyConfig``."""
    try:
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    except Exception as err:  # interpolation errors and the like
        raise ConfigError(f"config does not resolve: {err}") from err
    data.pop("hydra", None)
    study = from_mapping(StudyConfig, data, "")
    _check_name("robot", study.robot.name, ROBOTS)
    robot_cls = ROBOTS[study.robot.name]
    study.robot_params = from_mapping(robot_cls.Params, study.robot.params, "robot.params")
    _check_name("engine", study.engine.name, ENGINES)
    if study.engine.name not in engines_of(robot_cls):
        raise ConfigError(
            f"engine.name: robot '{robot_cls.name}' runs on the engines {', '.join(engines_of(robot_cls))}, "
            f"not '{study.engine.name}'"
        )
    study.engine_settings = from_mapping(ENGINES[study.engine.name].Settings, study.engine.settings, "engine.settings")
    bad = [k for k in study.evaluation.engine_settings if k not in ENGINES]
    if bad:
        raise ConfigError(
            f"'evaluation.engine_settings' is keyed by engine name ({', '.join(ENGINES)}), "
            f"got {', '.join(map(str, bad))}"
        )
    from_mapping(
        ENGINES[study.engine.name].Settings,
        {**study.engine.settings, **study.evaluation.engine_settings.get(study.engine.name, {})},
        f"evaluation.engine_settings.{study.engine.name}",
    )
    _check_name("disturbance", study.disturbance.name, DISTURBANCES)
    _check_name("design", study.design.name, DESIGNS)
    _validate_sections(study)
    if DISTURBANCES[study.disturbance.name].channel not in robot_cls.disturbance_names:
        fits = [n for n in DISTURBANCES if DISTURBANCES[n].channel in robot_cls.disturbance_names]
        raise ConfigError(
            f"disturbance '{study.disturbance.name}' is not accepted by robot '{robot_cls.name}'; "
            f"allowed: {', '.join(fits)}"
        )
    c = study.controller
    study.robot_inputs = tuple(robot_cls(study.robot_params).input_names)
    fits = [o for o in group_options("controller") if _controller_robot(o) in (None, robot_cls.name)]
    if c.robot is not None and c.robot != robot_cls.name:
        raise ConfigError(
            f"controller '{c.name}' is for robot '{c.robot}', not '{robot_cls.name}'. "
            f"Controllers for {robot_cls.name}: {', '.join(fits) or '(none)'}"
        )
    if c.section not in robot_cls.sections:
        raise ConfigError(
            f"'controller.section' is '{c.section}'; robot '{robot_cls.name}' decides its inputs at: "
            f"{', '.join(robot_cls.sections)}"
        )
    updates = robot_cls.configure(study.robot.params, section=c.section, sensors=c.sensors, engine=study.engine.name)
    if updates:  # parameters the study's choices set (the robot's section, say): in the config and its key alike
        study.robot.params = {**study.robot.params, **updates}
        for k, v in updates.items():
            setattr(study.robot_params, k, v)
    robot = robot_cls(study.robot_params)  # cheap: plants are built only by the engines
    study.state_names = tuple(robot.state_names)  # the section state's, at the controller's section
    if c.inputs == "all":
        c.inputs = list(robot.input_names)
    elif isinstance(c.inputs, str):
        raise ConfigError(f"'controller.inputs' must be a list of input names or 'all', got {c.inputs!r}")
    for name in c.inputs:
        if name not in robot.input_names:
            import difflib

            near = difflib.get_close_matches(name, robot.input_names, n=1)
            hint = f" Did you mean '{near[0]}'?" if near else ""
            raise ConfigError(
                f"'controller.inputs' has '{name}', not an input of robot '{robot.name}'. "
                f"Allowed: {', '.join(robot.input_names)}.{hint}"
            )
    if not c.inputs:
        raise ConfigError("'controller.inputs' is empty: list at least one of " + ", ".join(robot.input_names))
    plugin = study_of(study)
    if c.nominal is None and not (plugin is not None and plugin.finds_gait):
        raise ConfigError(
            f"'controller.nominal' is null (from the limit cycle), but robot '{robot.name}' takes u* from the "
            f"controller (no study finds its gait): give {len(c.inputs)} value(s), one per input"
        )
    if c.nominal is not None and len(c.nominal) != len(c.inputs):
        raise ConfigError(f"'controller.nominal' needs {len(c.inputs)} values (one per input), got {c.nominal}")
    study.input_limits = _input_limits(c.limits, c.inputs)
    if c.limits_about == "nominal":
        off = [(n, lo, hi) for n, (lo, hi) in zip(c.inputs, study.input_limits) if not lo <= 0.0 <= hi]
        if off:
            raise ConfigError(
                "'controller.limits' with controller.limits_about=nominal are offsets from u*, so each "
                "[low, high] must hold 0 (u* itself); " + "; ".join(f"'{n}' has [{lo:g}, {hi:g}]" for n, lo, hi in off)
            )
    if c.input_scale is not None and len(c.input_scale) != len(c.inputs):
        raise ConfigError(f"'controller.input_scale' needs {len(c.inputs)} values (one per input), got {c.input_scale}")
    n_x = len(robot.state_names)
    q_number = isinstance(study.design.lqr.Q, (int, float))
    study.design.lqr.Q = _diag(study.design.lqr.Q, n_x, "design.lqr.Q")
    if q_number:  # a number weighs the section states (not what the law holds or a sensor measures: lqr_state_weight)
        study.design.lqr.Q = [q * robot.lqr_state_weight(n) for n, q in zip(robot.state_names, study.design.lqr.Q)]
    if c.section in SECTION_LAWS and study.design.name == "regression_cmaes":
        raise ConfigError(
            f"design=regression_cmaes fits a law decided at one section; controller '{c.name}' decides its "
            f"inputs at several (controller.section={c.section}): use a section of one decision, "
            f"not {c.section}"
        )
    study.design.lqr.R = _diag(study.design.lqr.R, len(c.inputs), "design.lqr.R")
    if c.sensors is not None:
        bad = [n for n in c.sensors if n not in robot.state_names]
        if bad or not c.sensors:
            raise ConfigError(
                f"'controller.sensors' must name section states of robot '{robot.name}' "
                f"({', '.join(robot.state_names)}), got {c.sensors}"
            )
        if study.design.name != "regression_cmaes":
            raise ConfigError(
                f"controller '{c.name}' reads only {c.sensors}: design it with design=regression_cmaes "
                f"(LQR gives a full-state gain), not design={study.design.name}"
            )
    elif study.design.name == "regression_cmaes":
        raise ConfigError(
            "design=regression_cmaes fits a reduced-order law: the controller must list its "
            "'controller.sensors' (e.g. controller=pushoff_reduced)"
        )
    if study.design.name == "regression_cmaes" and study.design.regression is None:
        raise ConfigError(
            "design 'regression_cmaes' needs a 'design.regression' section (see conf/design/regression_cmaes.yaml)"
        )
    if DESIGNS[study.design.name].needs_cmaes and study.design.cmaes is None:
        raise ConfigError(f"design '{study.design.name}' needs a 'design.cmaes' section (see conf/design/cmaes.yaml)")
    if study.design.cmaes is not None and study.design.cmaes.scale_floor == "auto":
        study.design.cmaes.scale_floor = "row_column" if c.section in SECTION_LAWS else "mean"
    ev = study.evaluation
    _check_initial_magnitudes(ev)
    if ev.patterns + ev.holdout_patterns >= GENERATION_PATTERN_BASE:
        raise ConfigError(
            f"'evaluation.patterns' + 'evaluation.holdout_patterns' must stay below {GENERATION_PATTERN_BASE} "
            f"(the patterns of CMA-ES's per-generation draws start there), got {ev.patterns + ev.holdout_patterns}"
        )
    reg = study.design.regression if study.design.name == "regression_cmaes" else None
    if reg is not None and reg.seed == ev.seed:
        raise ConfigError(
            f"'design.regression.seed' must differ from 'evaluation.seed' (both {ev.seed}): the regression "
            f"would fit its law on the evaluation's own patterns 0-{reg.patterns - 1}, held-out ones among "
            "them where it samples more patterns than the evaluation scores on; give it another seed "
            "(the default is 7)"
        )
    if DESIGNS[study.design.name].run is not None and plugin is None:
        raise ConfigError(
            f"design '{study.design.name}' is a study's own design, and no study takes this run (robot '{robot.name}')"
        )
    if plugin is not None and plugin.validate is not None:
        plugin.validate(study)
    return study


def _validate_sections(study: StudyConfig) -> None:
    """The config sections only a study reads (``Study.config_sections``: design.gait, evaluation.terrain), each
    built from its study's schema when present."""
    groups = {"design": study.design, "evaluation": study.evaluation}
    for plugin in STUDIES.values():
        for (group, key), schema in plugin.config_sections.items():
            value = getattr(groups[group], key)
            if value is not None:
                setattr(groups[group], key, from_mapping(schema, value, f"{group}.{key}"))


def _compose(overrides: list[str]):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=overrides)


def check_overrides(overrides: list[str]) -> None:
    """Reject bad command-line overrides before Hydra runs, naming the nearest valid name.

    ``group=option`` must name a YAML file of the group; ``a.b.c=value`` must name an
    existing key (Hydra's own messages say neither what is near nor, for keys, what is allowed).
    """
    import difflib

    from omegaconf import DictConfig

    groups = sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir())
    group_overrides, key_overrides = [], []
    for ov in overrides:
        if "=" not in ov or ov.lstrip("+~").startswith("hydra"):
            continue
        key, value = ov.split("=", 1)
        added = key.startswith(("+", "~"))
        key = key.lstrip("+~")
        if key in groups:
            options = group_options(key)
            is_list = value.startswith("[") and value.endswith("]")  # several options of one group at once
            for option in (value[1:-1] if is_list else value).split(","):
                option = option.strip()
                if option and option not in options and not option.startswith(("range(", "choice(", "glob(")):
                    near = difflib.get_close_matches(option, options, n=1)
                    hint = f" Did you mean '{near[0]}'?" if near else ""
                    raise ConfigError(
                        f"Unknown {key} '{option}' in override '{ov}'. Allowed: {', '.join(options)}.{hint}"
                    )
            group_overrides.append(f"{'+' if added else ''}{key}={value if is_list else value.split(',')[0].strip()}")
        elif not added and ("." in key or key in ("store", "report_name")):
            key_overrides.append(key)
    if not key_overrides:
        return
    cfg = _compose(group_overrides)
    for key in key_overrides:
        node, walked = cfg, []
        for part in key.split("."):
            if not isinstance(node, DictConfig):
                break
            if part not in node:
                allowed = [str(k) for k in node.keys()]
                near = difflib.get_close_matches(part, allowed, n=1)
                where = ".".join(walked) or "the config"
                hint = f" Did you mean '{'.'.join([*walked, near[0]])}'?" if near else ""
                raise ConfigError(
                    f"Unknown key '{key}' in the overrides: {where} has no '{part}'. "
                    f"Allowed: {', '.join(allowed)}.{hint} (Prefix with '+' to add a new key.)"
                )
            node = node[part]
            walked.append(part)
