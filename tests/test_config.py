"""Config schemas: every option of every group composes and validates; bad input fails clearly."""

from __future__ import annotations

import pytest

from conftest import CONF, compose
from pipeline.registry import DESIGNS, DISTURBANCES
from pipeline.schema import check_overrides, group_options, validate
from plants import ROBOTS, ConfigError
from plants.engines import ENGINES


def test_default_config_validates():
    study = validate(compose())
    assert study.robot.name == "compass_gait"
    assert study.design.lqr.Q == [1.0] * 4  # a scalar weight becomes the diagonal


def test_the_walker_selects_its_own_controller_and_evaluation_unless_told():
    study = validate(compose(["robot=walker3d"]))
    assert study.robot_params.gait == "normal"
    assert study.controller.name == "pushoff" and study.evaluation.name == "walker3d"
    assert study.controller.nominal is None and study.controller.section == "strike"
    assert study.input_limits == [(-150.0, 150.0)]
    chosen = validate(compose(["robot=walker3d", "controller=foot_placement", "evaluation=quick"]))
    assert chosen.controller.name == "foot_placement" and chosen.evaluation.name == "quick"
    assert chosen.input_limits == [(-0.40, 0.25), (0.20, 1.30)]  # one [low, high] per input
    # the reference engine steps from mid-stance only: the default push-off family (decided at the strike) is refused
    # there
    assert validate(compose(["robot=walker3d", "engine=drake", "controller=foot_placement"])).engine.name == "drake"
    with pytest.raises(ConfigError, match="compiled engine only"):
        validate(compose(["robot=walker3d", "engine=drake"]))
    at_strike = validate(compose(["robot=walker3d"]))
    assert at_strike.robot_params.section == "strike" and len(at_strike.state_names) == 10 == len(
        at_strike.design.lqr.Q
    )
    assert validate(compose(["robot=walker3d", "design=cmaes"])).design.cmaes.scale_floor == "mean"  # auto, one section
    reduced = validate(
        compose(
            [
                "robot=walker3d",
                "controller=pushoff_reduced",
                "design=regression_cmaes",
                "controller.sensors=[step_period,ankle_roll_rate]",
            ]
        )
    )
    assert reduced.robot_params.period_in_state and reduced.state_names[-1] == "step_period"
    assert reduced.design.lqr.Q == [1.0] * 10 + [0.0]  # a number weighs the walker's states, not the sensor
    with pytest.raises(ConfigError, match="'robot.params.gait' must be one of 'slow', 'normal'"):
        validate(compose(["robot=walker3d", "robot.params.gait=fast"]))


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["robot=walker3d", "controller.limits=[[0.0,1.0],[0.0,1.0]]"], "needs one per input"),
        (
            ["robot=walker3d", "controller.limits=[[1.0,0.0]]"],
            "for 'pushoff_torque' must be \\[low, high\\] with low < high",
        ),
        (
            ["robot=walker3d", "controller.limits_about=nominal", "controller.limits=[[10.0,150.0]]"],
            "offsets from u\\*, so each \\[low, high\\] must hold 0 .*'pushoff_torque' has \\[10, 150\\]",
        ),
        (
            ["robot=walker3d", "controller.limits_about=relative"],
            "'controller.limits_about' must be one of 'absolute', 'nominal'",
        ),
        (["robot=walker3d", "controller.section=post_impact"], "decides its inputs at: midstance, strike, per_input"),
        (["robot=walker3d", "+robot.params.section=midstance"], "set controller.section"),
        (["robot=walker3d", "controller.input_scale=[1.0,2.0]"], "'controller.input_scale' needs 1 values"),
        (
            [
                "robot=walker3d",
                "controller=pushoff_reduced",
                "design=regression_cmaes",
                "controller.section=midstance",
                "controller.sensors=[step_period]",
            ],
            "measures at the strike: controller.section must be strike",
        ),
        (
            ["robot=walker3d", "controller=all_inputs", "design=regression_cmaes", "+controller.sensors=[ankle_roll]"],
            "decides its inputs at several",
        ),
        (["controller.nominal=null"], "takes u\\* from the controller"),
        (
            ["robot=walker3d", "evaluation.engine_settings.compiled.method=rk4"],
            "evaluation.engine_settings.compiled.method",
        ),
        (["robot=walker3d", "+evaluation.engine_settings.fast={}"], "keyed by engine name"),
        (
            [
                "robot=walker3d",
                "controller=foot_placement",
                "engine=drake",
                "robot.params.lateral_impulse_at=before_strike",
            ],
            "before_strike is built in the compiled engine only",
        ),
    ],
)
def test_walker_controller_errors_name_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(compose(overrides))


def _with_its_robot(group: str, option: str) -> list[str]:
    """Overrides selecting ``option`` together with a robot and controller it fits."""
    from pipeline.schema import _controller_robot

    if group == "controller":
        robot = _controller_robot(option)
        reduced = ["design=regression_cmaes"] if option == "pushoff_reduced" else []  # a law on a few sensors
        return [f"controller={option}"] + ([f"robot={robot}"] if robot else []) + reduced
    if group == "design" and option == "regression_cmaes":
        return ["design=regression_cmaes", "robot=walker3d", "controller=pushoff_reduced"]
    if group == "robot":
        controller = next((o for o in group_options("controller") if _controller_robot(o) in (None, option)), None)
        return [f"robot={option}"] + ([f"controller={controller}"] if controller else [])
    if group == "design" and option.startswith("hzd_"):  # gait designs: the planar biped, evaluated on terrains
        return ["design=" + option, "robot=planar_biped", "controller=hzd_bezier", "evaluation=terrain"]
    if group == "disturbance" and option in ("lateral_impulse", "single_impulse"):  # the 3-D walker's only
        return [f"{group}={option}", "robot=walker3d"]
    return [f"{group}={option}"]


@pytest.mark.parametrize(
    "overrides, expected",
    [
        (["design=hzd_nominal"], "needs robot=planar_biped"),
        (["design=hzd_nominal", "robot=planar_biped", "controller=hzd_bezier"], "use evaluation=terrain"),
        (
            [
                "design=hzd_nominal",
                "robot=planar_biped",
                "controller=hzd_bezier",
                "evaluation=terrain",
                "evaluation.terrain.kinds=[steep]",
            ],
            "must list step and/or sloped",
        ),
        (
            [
                "design=hzd_nominal",
                "robot=planar_biped",
                "controller=hzd_bezier",
                "evaluation=terrain",
                "evaluation.terrain.replay_csv=/nonexistent/course.csv",
            ],
            "replay_csv.*course.csv",
        ),
        (
            [
                "design=hzd_nominal",
                "robot=planar_biped",
                "controller=hzd_bezier",
                "evaluation=terrain",
                "design.gait.robust=maybe",
            ],
            "must be one of 'none', 'scaled', 'unscaled'",
        ),
        (
            [
                "design=hzd_nominal",
                "robot=planar_biped",
                "controller=hzd_bezier",
                "evaluation=terrain",
                "design.gait.phase_bounds=[0.3,0.1]",
            ],
            r"phase_bounds' must be \[lo, hi\] with 0 < lo < hi",
        ),
        (
            [
                "design=hzd_nominal",
                "robot=planar_biped",
                "controller=hzd_bezier",
                "evaluation=terrain",
                "design.gait.phase_range=free",
                "design.gait.phase_bounds=[0.3,0.5]",
            ],
            r"phase range .*-0.28, 0.28.* outside design.gait.phase_bounds",
        ),
        (
            ["robot=planar_biped", "controller=hzd_bezier", "+robot.params.theta_max=0.3"],
            "Unknown key 'robot.params.theta_max'",
        ),
    ],
)
def test_gait_study_configs_fail_before_simulating(overrides, expected):
    with pytest.raises(ConfigError, match=expected):
        validate(compose(overrides))


@pytest.mark.parametrize("group", ["robot", "controller", "disturbance", "design", "evaluation", "engine", "executor"])
def test_every_option_of_every_group_validates(group):
    options = group_options(group)
    assert options, f"conf/{group} is empty"
    for option in options:
        validate(compose(_with_its_robot(group, option)))


def test_a_controller_for_another_robot_names_the_right_ones():
    with pytest.raises(
        ConfigError, match="controller 'hip_torque' is for robot 'compass_gait', not 'planar_biped'.*hzd_bezier"
    ):
        validate(compose(["robot=planar_biped"]))


@pytest.mark.parametrize(
    "group, registry", [("robot", ROBOTS), ("engine", ENGINES), ("disturbance", DISTURBANCES), ("design", DESIGNS)]
)
def test_conf_options_and_registries_agree(group, registry):
    assert set(group_options(group)) == set(registry), f"conf/{group}/*.yaml and the {group} registry differ"


@pytest.mark.parametrize(
    "override, expected",
    [
        (["robot.params.mass_hip=-1"], "'robot.params.mass_hip' must be a number in (0, inf) kg, got -1"),
        (["+robot.params.mass_hipp=3"], "Did you mean 'robot.params.mass_hip'?"),
        (["evaluation.n_steps=0"], "'evaluation.n_steps' must be a number in [1, inf) steps, got 0"),
        (["evaluation.n_steps=ten"], "'evaluation.n_steps' must be int, got 'ten'"),
        (["engine.settings.integrator=rk4"], "must be one of 'runge_kutta3', 'runge_kutta5'"),
        (["controller.inputs=[hip_torq]"], "Did you mean 'hip_torque'?"),
        (["controller.nominal=[0.0,1.0]"], "'controller.nominal' needs 1 values"),
        (["design.lqr.Q=[1.0,2.0]"], "'design.lqr.Q' must have 4 entries"),
        (["+design.cmaes.populaton=3"], "Did you mean 'design.cmaes.population'?"),
        (["design.cmaes.sigma0=0"], "'design.cmaes.sigma0' must be a number in (0, inf)"),
        (
            ["+evaluation.initial_magnitude_by_disturbance.ground_hight=0.01"],
            "'evaluation.initial_magnitude_by_disturbance' is keyed by disturbance name (ground_height, "
            "lateral_impulse",
        ),
        (
            ["+evaluation.initial_magnitude_by_disturbance.ground_height=2.0"],
            "'evaluation.initial_magnitude_by_disturbance.ground_height' must be a number in (0, "
            "evaluation.max_magnitude = 1.0], got 2.0",
        ),
        (
            ["+evaluation.initial_magnitude_by_disturbance.ground_height=high"],
            "'evaluation.initial_magnitude_by_disturbance.ground_height' must be a number in (0, "
            "evaluation.max_magnitude = 1.0], got 'high'",
        ),
        (
            ["evaluation.initial_magnitude=1.5"],
            "'evaluation.initial_magnitude' must be a number in (0, evaluation.max_magnitude = 1.0], got 1.5",
        ),
    ],
)
def test_bad_values_name_key_value_and_allowed(override, expected):
    if "engine.settings.integrator" in override[0]:
        override = ["engine=drake", *override]
    with pytest.raises(ConfigError) as err:
        validate(compose(override))
    assert expected in str(err.value)


def test_misspelt_group_option_names_the_nearest():
    with pytest.raises(
        ConfigError, match=r"Unknown robot 'compas_gait'.*Allowed: compass_gait.*Did you mean 'compass_gait'"
    ):
        check_overrides(["robot=compas_gait"])
    with pytest.raises(ConfigError, match="Did you mean 'cmaes'"):
        check_overrides(["design=lqr,cmaess"])
    check_overrides(["design=lqr,cmaes", "evaluation.n_steps=3", "hydra.run.dir=x"])  # fine


def test_misspelt_override_key_names_the_nearest():
    with pytest.raises(
        ConfigError, match=r"Unknown key 'robot.params.mass_hipp'.*Did you mean 'robot.params.mass_hip'"
    ):
        check_overrides(["robot.params.mass_hipp=3"])
    with pytest.raises(ConfigError, match=r"Did you mean 'design.cmaes.population'"):
        check_overrides(["design=cmaes", "design.cmaes.populaton=3"])


@pytest.mark.parametrize("experiment", group_options("experiment"))
def test_every_experiment_preset_validates(experiment):
    validate(compose([f"+experiment={experiment}"]))
    check_overrides([f"+experiment={experiment}"])
    with pytest.raises(ConfigError, match=f"Did you mean '{experiment}'"):
        check_overrides([f"+experiment={experiment}x"])


CHECKED_GROUPS = ("robot", "controller", "disturbance", "design", "evaluation", "engine", "executor", "experiment")


def test_every_yaml_in_conf_is_one_a_test_composes():
    """Every YAML under conf/ is the root config, an option of a group the tests above validate one by one, or a
    launcher, and every launcher composes into Hydra's config with its plugin's target (none is a stray file no
    test reads)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from pipeline.schema import group_options

    stray = [
        str(p.relative_to(CONF))
        for p in CONF.rglob("*.yaml")
        if p.relative_to(CONF).as_posix() != "config.yaml"
        and p.relative_to(CONF).parts[0] not in CHECKED_GROUPS
        and p.parent.relative_to(CONF).as_posix() != "hydra/launcher"
    ]
    assert not stray, f"YAML files no test composes: {stray}"
    launchers = group_options("hydra/launcher")
    assert set(launchers) == {"parallel", "local_cluster", "slurm"}
    targets = {}
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        for name in launchers:
            cfg = hydra_compose("config", overrides=[f"hydra/launcher={name}"], return_hydra_config=True)
            targets[name] = cfg.hydra.launcher._target_
    assert targets["parallel"].endswith("JoblibLauncher") and targets["parallel"].startswith("hydra_plugins.")
    assert targets["local_cluster"].endswith("LocalLauncher") and targets["slurm"].endswith("SlurmLauncher")


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["robot=walker3d", "controller=pushoff_reduced"], "design it with design=regression_cmaes"),
        (["robot=walker3d", "design=regression_cmaes"], "must list its 'controller.sensors'"),
        (
            [
                "robot=walker3d",
                "controller=pushoff_reduced",
                "design=regression_cmaes",
                "controller.sensors=[ankle_speed]",
            ],
            "must name section states",
        ),
        (
            ["disturbance=single_impulse"],
            "not accepted by robot 'compass_gait'; allowed: ground_height, step_down, step_up, steps_down",
        ),
        # the regression's patterns on the evaluation's seed would be the evaluation's own and held-out patterns
        (
            ["robot=walker3d", "controller=pushoff_reduced", "design=regression_cmaes", "design.regression.seed=0"],
            r"'design.regression.seed' must differ from 'evaluation.seed' \(both 0\)",
        ),
    ],
)
def test_reduced_order_and_probe_configs_fail_before_simulating(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(compose(overrides))


def test_a_number_written_as_int_or_float_gives_the_same_config():
    """-90 on the command line and -90.0 in a YAML are one value of a float field, so one artifact key."""
    from studies.planar_biped.stages import stage_configs

    base = ["+experiment=planar_biped/gaits", "design=hzd_robust_scaled"]
    a = validate(compose(base + ["design.gait.min_retraction=-90", "design.gait.robust_heights=[1,-1]"]))
    b = validate(compose(base + ["design.gait.min_retraction=-90.0", "design.gait.robust_heights=[1.0,-1.0]"]))
    assert type(a.design.gait.min_retraction) is float and all(type(h) is float for h in a.design.gait.robust_heights)
    assert stage_configs(a) == stage_configs(b)
    assert type(validate(compose(["design=cmaes", "design.cmaes.population=6"])).design.cmaes.population) is int


def test_the_design_key_leaves_out_what_only_the_evaluation_reads():
    """The gait design never checks slip (nor runs the PD law): friction and law key the limit cycle on."""
    from studies.planar_biped.stages import stage_configs

    base = ["+experiment=planar_biped/gaits", "design=hzd_nominal"]
    a = stage_configs(validate(compose(base)))
    b = stage_configs(validate(compose(base + ["robot.params.ground_friction=0.8", "robot.params.law=full"])))
    assert a["gait_design"] == b["gait_design"]
    assert a["limit_cycle"] != b["limit_cycle"]
    assert b["limit_cycle"]["ground_friction"] == 0.8 and b["limit_cycle"]["law"] == "full"


@pytest.mark.parametrize("controller", ["step_width", "foot_placement", "ankle_roll", "pushoff", "all_inputs"])
def test_the_phase_start_falls_table_preset_is_its_parts(controller):
    """+experiment=walker3d/table2_phase_start_falls is the table on the phase-start-falls model with its design
    settings, stage for stage, and it sweeps the five families."""
    from omegaconf import OmegaConf

    from pipeline.orchestration import stage_configs

    long = [
        "+experiment=[walker3d/table2,walker3d/phase_start_falls]",
        "design.cmaes.patterns=per_generation",
        "design.cmaes.stable_only=true",
        "design.lqr.R=0.01",
    ]
    preset = stage_configs(
        validate(compose(["+experiment=walker3d/table2_phase_start_falls", f"controller={controller}"]))
    )
    assert preset == stage_configs(validate(compose([*long, f"controller={controller}"])))
    assert preset["cmaes"]["cmaes"]["max_generations"] == 300 and set(preset["lqr"]["lqr"]["R"]) == {0.01}
    from hydra import compose as hydra_compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        sweep = hydra_compose(
            "config", overrides=["+experiment=walker3d/table2_phase_start_falls"], return_hydra_config=True
        )
    assert (
        OmegaConf.select(sweep, "hydra.sweeper.params.controller")
        == "step_width,foot_placement,ankle_roll,pushoff,all_inputs"
    )


@pytest.mark.parametrize(
    "gait, disturbance",
    [
        ("normal", "ground_height"),
        ("slow", "ground_height"),
        ("normal", "lateral_impulse"),
        ("slow", "lateral_impulse"),
    ],
)
def test_the_fig6_preset_is_the_table_preset_at_80_generations_over_both_speeds_and_disturbances(gait, disturbance):
    """+experiment=walker3d/fig6_phase_start_falls is, job by job, the table preset at 80 generations with the speed
    and the disturbance swept, and it sweeps the five families at both speeds under both disturbances."""
    from hydra import compose as hydra_compose, initialize_config_dir
    from omegaconf import OmegaConf

    from pipeline.orchestration import stage_configs

    setting = [f"robot.params.gait={gait}", f"disturbance={disturbance}"]
    for controller in ("step_width", "foot_placement", "ankle_roll", "pushoff", "all_inputs"):
        job = [*setting, f"controller={controller}"]
        preset = stage_configs(validate(compose(["+experiment=walker3d/fig6_phase_start_falls", *job])))
        table = ["+experiment=walker3d/table2_phase_start_falls", "design.cmaes.max_generations=80", *job]
        assert preset == stage_configs(validate(compose(table))), controller
        assert preset["cmaes"]["cmaes"]["max_generations"] == 80
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        sweep = hydra_compose(
            "config", overrides=["+experiment=walker3d/fig6_phase_start_falls"], return_hydra_config=True
        )
    assert OmegaConf.to_container(sweep.hydra.sweeper.params) == {
        "controller": "step_width,foot_placement,ankle_roll,pushoff,all_inputs",
        "robot.params.gait": "normal,slow",
        "disturbance": "ground_height,lateral_impulse",
    }


@pytest.mark.parametrize(
    "sensors",
    [
        None,
        "[step_period,ankle_roll_rate]",
        "[step_period,toe_pitch,ankle_pitch,ankle_roll,toe_pitch_rate,ankle_pitch_rate,ankle_roll_rate]",
    ],
)
def test_the_reduced_order_preset_is_the_long_command(sensors):
    """+experiment=walker3d/reduced_pushoff is, stage for stage, the long command its header describes, with each
    sensor set dvc.yaml's figures stage runs."""
    from pipeline.orchestration import stage_configs

    extra = [] if sensors is None else [f"controller.sensors={sensors}"]
    long = [
        "+experiment=walker3d/phase_start_falls",
        "controller=pushoff_reduced",
        "design=regression_cmaes",
        "design.lqr.R=0.01",
        "design.cmaes.population=30",
        "design.cmaes.max_generations=30",
        "design.cmaes.patterns=per_generation",
        "design.cmaes.stable_only=true",
        *extra,
    ]
    study = validate(compose(["+experiment=walker3d/reduced_pushoff", *extra]))
    assert stage_configs(study) == stage_configs(validate(compose(long)))
    assert (study.controller.name, study.design.name, study.design.cmaes.population) == (
        "pushoff_reduced",
        "regression_cmaes",
        30,
    )
    if sensors is None:  # the study's one-gain law
        assert list(study.controller.sensors) == ["ankle_roll_rate"]


def _dvc_stage_overrides():
    """Each dvc.yaml stage's overrides, one list per combination of its comma-separated sweep values (the store and
    Hydra's own keys left out)."""
    import itertools
    import shlex

    import yaml

    from conftest import ROOT

    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    for name, stage in stages.items():
        cmds = stage["cmd"] if isinstance(stage["cmd"], list) else [stage["cmd"]]  # a stage may run several
        for cmd in cmds:
            words = shlex.split(cmd)
            assert words[0] == "legsim", name
            kept = [w for w in words[1:] if w != "-m" and not w.startswith(("store=", "hydra."))]
            choices = [
                [f"{w.split('=', 1)[0]}={v}" for v in w.split("=", 1)[1].split(",")]
                if "=" in w and "[" not in w
                else [w]
                for w in kept
            ]
            for combination in itertools.product(*choices):
                yield name, list(combination)


@pytest.mark.parametrize("stage, overrides", list(_dvc_stage_overrides()))
def test_every_dvc_stage_command_validates(stage, overrides):
    """A dvc.yaml stage whose overrides do not compose would fail only after `dvc repro` has run the stages before
    it (the CMA-ES tables take 27 min to over an hour)."""
    check_overrides(overrides)
    validate(compose(overrides))
