"""What a walker run's ``summary.json`` holds for its sweep index (``Study.results``): its family, model variant and
gait, the tolerance of its gains and of CMA-ES's seed on the design's and the held-out patterns, the closed loop's
multiplier and gait sensitivity norm, how the bouts just beyond the tolerance fell, and each stage's wall time."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from pipeline.evaluation import largest_magnitude_tried
from pipeline.registry import DISTURBANCES
from reports.html import seed_tolerance
from reports.sweep_index import fall_beyond_tolerance, held_out_figures

from .published import variant


def run_results(run) -> dict[str, Any]:
    arts, s = run.artifacts, run.study
    ev, lc = arts["evaluate"].summary, arts["limit_cycle"].summary
    h_seed = seed_tolerance(arts["cmaes"].table) if "cmaes" in arts else ev["h_mean"]
    return {
        "walker_control": {
            "family": s.controller.name,
            "variant": variant(asdict(s.robot_params)),
            "section": s.controller.section,
            "gait": lc["gait"],
            "disturbance": s.disturbance.name,
            "h": ev["h_mean"],
            "unit": ev["unit"],
            "gains_from": ev["gains_from"],
            "max_floquet": ev["closed_loop_max_multiplier"],
            "gsn": ev.get("gait_sensitivity_norm"),
            "undisturbed": ev.get("undisturbed"),
            # CMA-ES's seed (its generation 0), or the gains evaluated when CMA-ES did not run: the LQR gain, or for a
            # reduced-order law (design=regression_cmaes) the regression's
            "seed_from": "regression" if "regression" in arts else "lqr",
            "h_lqr": h_seed,
            # CMA-ES's seed on the design's pattern(s) met no fall on any of them: its mean is then the largest
            # magnitude tried (the history keeps no searches, so a mean with some patterns capped goes unmarked)
            "capped_seed": "cmaes" in arts
            and h_seed == largest_magnitude_tried(s.evaluation, DISTURBANCES[s.disturbance.name]),
            "generations": arts["cmaes"].summary["generations"] if "cmaes" in arts else 0,
            "cmaes_seed": s.design.cmaes.seed if "cmaes" in arts else None,
            "wall_s": {k: a.summary.get("wall_time_s") for k, a in arts.items()},
            "fall_beyond": fall_beyond_tolerance(arts["evaluate"].table),
            # the evaluation's own patterns whose search met no fall up to evaluation.max_magnitude (a lower bound)
            "capped": int(sum(ev.get("capped", []))),
            # on the evaluation's held-out patterns (none if evaluation.holdout_patterns = 0): the final gains, and
            # the gains CMA-ES started from (LQR's or the regression's: seed_from)
            "held_out": held_out_figures(ev.get("held_out")),
            "held_out_lqr": held_out_figures(ev.get("held_out_seed") if "cmaes" in arts else ev.get("held_out")),
        }
    }
