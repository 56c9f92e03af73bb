"""The planar biped's robust gait study (robot ``planar_biped``), as a plug-in: virtual-constraint gaits
designed to tolerate unknown terrain heights, walked over thousands of steps of random terrain.

``gait_design``: the Nominal and robust gait optimizations; ``stages``: its chain (gait design -> limit
cycle -> terrain evaluation -> efficiency), run by its design methods ``hzd_*``; ``terrain``: seeded
terrains and lab-course replay; ``schema`` and ``rules``: its config sections and rules; ``published``:
the study's tables; ``report``: its report page and sweep tables. Spec and tables:
docs/studies/planar_biped.md.
"""

from pipeline.registry import DESIGNS, STUDIES, DesignMethod, Study

from .schema import GaitDesignConfig, TerrainEvaluationConfig

DESIGN_NAMES = ("hzd_nominal", "hzd_robust_scaled", "hzd_robust_unscaled", "hzd_given")


def _run(ctx):
    from .stages import run_gait_study

    run_gait_study(ctx)


def _validate(study):
    from .rules import validate

    validate(study)


def _report(run, overrides=None):
    from .report import report

    return report(run, overrides)


def _results(run):
    from .report import run_results

    return run_results(run)


def _sweep_tables(jobs):
    from .report import sweep_tables

    return sweep_tables(jobs)


def _console(run):
    stats = run.artifacts["terrain_evaluation"].summary["statistics"]
    line = "steps before falling (mean): " + ", ".join(
        f"{k} {v['mean']:.0f} ({v['finished']}/{v['trials']} finished)" for k, v in stats.items()
    )
    import numpy as np

    return [line], float(np.mean([v["mean"] for v in stats.values()]))


for _name in DESIGN_NAMES:  # the gait is the design, evaluated on terrains
    DESIGNS.add(_name)(
        DesignMethod(_name, ("gait_design", "limit_cycle", "terrain_evaluation", "efficiency"), run=_run)
    )
STUDIES.add("planar_biped")(
    Study(
        "planar_biped",
        applies=lambda study: study.design.name in DESIGN_NAMES,
        validate=_validate,
        report=_report,
        results=_results,
        sweep_tables=_sweep_tables,
        console=_console,
        config_sections={("design", "gait"): GaitDesignConfig, ("evaluation", "terrain"): TerrainEvaluationConfig},
    )
)
