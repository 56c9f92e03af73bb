"""Kim & Collins' once-per-step balance study of a 3-D walker (robot ``walker3d``), as a plug-in.

``gait``: the gait search at the study's targets and a traced step (the run's limit cycle); ``sections``: the
all-inputs law decided at two sections; ``analysis``: the linear-model analyses; ``continuation``: gait
continuation along a parameter path (``python -m studies.walker3d.continuation``); ``published``: the
study's figures; ``findings``: its findings checked on a sweep; ``results`` and ``report``: what a run's
summary holds, its report page and the sweep tables. Spec and tables: docs/studies/walker3d.md.
"""

from pipeline.registry import SECTION_LAWS, STUDIES, Study

from .sections import PerInputSections


def _limit_cycle(ctx):
    from .gait import limit_cycle

    return limit_cycle(ctx)


def _after_linearize(ctx, lc, lin):
    from .analysis import after_linearize

    after_linearize(ctx, lc, lin)


def _report(run, overrides=None):
    from .report import report

    return report(run, overrides)


def _results(run):
    from .results import run_results

    return run_results(run)


def _sweep_tables(jobs):
    from .report import sweep_tables

    return sweep_tables(jobs)


def _console(run):
    L = run.artifacts["limit_cycle"].summary
    return [
        f"walker3d {L['gait']} gait: {L['speed_mps']:.4f} m/s, step length {L['step_length_m']:.4f} m, width "
        f"{L['step_width_m']:.4f} m (targets {L['targets']}); largest Floquet multiplier {L['max_floquet']:.3f}"
    ], None


SECTION_LAWS.add("per_input")(PerInputSections())
STUDIES.add("walker3d")(
    Study(
        "walker3d",
        applies=lambda study: study.robot.name == "walker3d",
        finds_gait=True,
        limit_cycle=_limit_cycle,
        after_linearize=_after_linearize,
        report=_report,
        results=_results,
        sweep_tables=_sweep_tables,
        console=_console,
    )
)
