"""The HTML report of a run: the core's sections, or the page its study plug-in builds (``Study.report``).

One file with inline CSS and SVG figures, viewable with no network. Every table carries the stage and
artifact key that produced it; the provenance section lists each artifact's resolved config slice,
upstream keys, package versions, commit and time.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from pipeline.evaluation import capped_counts, capped_text, departure_text, inert_states
from pipeline.stages import sensor_mask
from pipeline.store import atomic_write_bytes

from .elements import figure, fmt, matrix_rows, page, provenance, run_note, source, table


def _cmaes_figure(art) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = art.table
    per_generation = (art.config.get("cmaes") or {}).get("patterns") == "per_generation"
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(t["generation"], t["h_best"], "o-", label="best of generation")
    if per_generation:  # each generation on its own draw: no best so far; the result is the search's mean
        ax.axhline(
            art.summary["h_best"],
            color="tab:green",
            ls="--",
            label="result: the search's mean, on the evaluation's patterns",
        )
    else:
        ax.plot(t["generation"], t["h_best_so_far"], "s--", label="best so far")
    ax.set_xlabel("generation (0 = LQR seed)")
    ax.set_ylabel("max. tolerable disturbance h")
    ax.grid(alpha=0.3)
    ax.legend()
    how = (
        " Each generation scored on a new draw of patterns (design.cmaes.patterns=per_generation); generation 0 on the "
        "evaluation's own."
        if per_generation
        else ""
    )
    graded = (art.config.get("cmaes") or {}).get("cost") == "graded_h"
    cost = (
        "1/h graded: each pattern's h raised, within its bisection bracket, by the share of the bout its first "
        "failing magnitude lasted (design.cmaes.cost=graded_h); h plotted"
        if graded
        else "1/h"
    )
    return figure(fig, f"CMA-ES convergence: cost {cost}.{how} Source: {source(art)}")


def _bouts_figure(art, unit: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = art.table
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for pattern, g in t.groupby("pattern"):
        ok = g[g["survived"]]
        bad = g[~g["survived"]]
        ax.plot(ok["magnitude"], ok["steps"], "o", color="tab:green", label="survived" if pattern == 0 else None)
        ax.plot(bad["magnitude"], bad["steps"], "x", color="tab:red", label="fell / failed" if pattern == 0 else None)
    ax.set_xlabel(f"disturbance magnitude ({unit})")
    ax.set_ylabel("steps completed")
    ax.grid(alpha=0.3)
    ax.legend()
    return figure(fig, f"Tolerance search: every bout tried. Source: {source(art)}")


def _inert_note(lin, study) -> str:
    """Names the section states whose gains CMA-ES searched and which do nothing (``pipeline.evaluation.inert_states``),
    if any."""
    A, B, W = (lin.matrix(m) for m in ("A", "B", "W"))
    states = list(dict.fromkeys(lin.table[lin.table["matrix"] == "A"]["row"]))
    if A.shape != (len(states), len(states)) or B.shape[0] != A.shape[0] or W.shape[0] != A.shape[0]:
        return ""  # not one square map (a law decided at two sections keeps its halves apart)
    mask = sensor_mask(study)  # None: every gain searched
    if mask is not None and mask.shape[1] != len(states):
        return ""
    searched = [mask is None or bool(mask[:, j].any()) for j in range(len(states))]
    inert = [n for n, z, m in zip(states, inert_states(A, B, W), searched) if z and m]
    if not inert:
        return ""
    return (
        f"<p class='note'>CMA-ES searched gains on states that never leave their fixed-point value at this section "
        f"(their rows of B and W are zero, and A feeds them only from states that do not move either): "
        f"{html.escape(', '.join(inert))}. Those gains do nothing: the cost is flat along them, selection does not "
        f"hold the search's spread there in check, and sigma is no measure of its convergence (the table's "
        f"spread_min and spread_max are each searched gain's standard deviation, sigma sqrt(diag C), in units of "
        f"its scale).</p>"
    )


def seed_tolerance(history) -> float | None:
    """CMA-ES's seed on the design's pattern(s): its history's generation 0 h, or None where design.cmaes.stable_only
    refused the seed unsimulated (its h of 0 there is a score, not a measured tolerance)."""
    first = history.iloc[0]
    if "refused" in history.columns and int(first["refused"]):
        return None
    return float(first["h_best"])


def _sensitivity_parts(summary: dict) -> str:
    """The gait sensitivity norm's two parts: the disturbed step's own term (about 1 / v_z where the step ends at the
    lowered landing) and the norm of the steps after it (the controller's recovery); '-' for an artifact computed
    before the parts were recorded or a robot without a ground-height channel."""
    g = summary.get("gait_sensitivity")
    if not g or not np.isfinite(g["norm"]):
        return "-"
    return f"{g['first_term']:+.3g} / {g['norm_after_first']:.3g}"


def controller_sections(run) -> tuple[list[str], list[str]]:
    """The once-per-step controller's sections of a run that has them: (tolerance, [linearization, gains, bouts])."""
    s, arts = run.study, run.artifacts
    lin, ev = arts["linearize"], arts["evaluate"]
    parts = []
    e = ev.summary
    parts.append("<h2 id='tolerance'>Tolerance per controller and design method</h2>")
    parts.append(
        table(
            [
                {
                    "controller": s.controller.name,
                    "design": s.design.name,
                    "gains from": e["gains_from"],
                    f"max. tolerable {s.disturbance.name} ({e['unit']})": e["h_mean"],
                    "std over patterns": e["h_std"],
                    "per pattern": e["h_per_pattern"],
                    "closed-loop max |Floquet|": e["closed_loop_max_multiplier"],
                    "gait sensitivity norm (20 steps after a 1 mm step down; step period)": e.get(
                        "gait_sensitivity_norm", "-"
                    ),
                    "its parts (s/m): the disturbed step's term / the norm of the rest": _sensitivity_parts(e),
                    "undisturbed from x* over the bout length": departure_text(e.get("undisturbed")),
                    "positive work per step at h (J)": e["positive_work_at_h_J"] or "-",
                    "artifact": ev.key,
                }
            ],
            source(ev),
        )
    )
    capped = capped_counts(e)
    if capped:
        parts.append(
            "<p class='note'><b>Lower bounds, not tolerances:</b> the search met no fall at any magnitude "
            f"it tried up to evaluation.max_magnitude ({s.evaluation.max_magnitude:g} {e['unit']}) on "
            f"{capped_text(capped)}, so those figures are the largest magnitude tried (at or below it). Raise "
            "evaluation.max_magnitude, or check that "
            "the disturbance acts on this model.</p>"
        )
    if "lqr" in arts and run.gains_stage == "cmaes":
        h0 = seed_tolerance(arts["cmaes"].table)
        parts.append(
            "<p class='note'>Seed gain's tolerance (LQR, or the regression for a reduced law) on the same patterns "
            "(CMA-ES generation 0): "
            + (
                "not simulated: design.cmaes.stable_only refused it (the designed gait is not linearly stable under it)"
                if h0 is None
                else f"{h0:.6g} {e['unit']}"
            )
            + f"; CMA-ES result: {arts['cmaes'].summary['h_best']:.6g} {e['unit']}"
            + (
                f"; on {len(e['held_out']['patterns'])} held-out patterns {e['held_out_seed']['h_mean']:.6g} (seed) "
                "and "
                f"{e['held_out']['h_mean']:.6g} {e['unit']} (CMA-ES)"
                if "held_out_seed" in e
                else ""
            )
            + ".</p>"
        )

    head, parts = parts, []
    parts.append("<h2 id='linearization'>Step-to-step linearization</h2>")
    parts.append(
        f"<p class='note'>x<sub>n+1</sub> - x* = A (x<sub>n</sub> - x*) + B (u<sub>n</sub> - u*) + W w<sub>n</sub>; "
        f"central differences with step {lin.summary['fd_step'] / 2:g} (linearize.fd_step = "
        f"{lin.summary['fd_step']:g}, halved; times each input's and disturbance's scale); the step "
        f"{lin.summary['fd_step']:g} gave [A B W] within {lin.summary['halving_change']:.2e} (relative) of "
        f"these.</p>"
    )
    for name in ("A", "B", "W"):
        parts.append(f"<h3>{name}</h3>" + table(matrix_rows(lin, name), source(lin)))
    parts.append(table([{"open-loop |Floquet multipliers|": lin.summary["open_loop_multipliers_abs"]}], source(lin)))

    parts.append("<h2 id='gains'>Gains</h2>")
    if "lqr" in arts:
        q = arts["lqr"]
        parts.append(f"<h3>LQR (Q = diag{fmt(q.summary['Q'])}, R = diag{fmt(q.summary['R'])})</h3>")
        parts.append(table(matrix_rows(q, "K"), source(q)))
        parts.append(
            table([{"closed-loop |Floquet multipliers| (LQR)": q.summary["closed_loop_multipliers_abs"]}], source(q))
        )
    if "cmaes" in arts:
        c = arts["cmaes"]
        K = np.asarray(c.summary["K"])
        parts.append("<h3>CMA-ES</h3>")
        parts.append(
            table(
                [{"": u, **dict(zip(c.summary["states"], K[i]))} for i, u in enumerate(c.summary["inputs"])], source(c)
            )
        )
        parts.append(_cmaes_figure(c))
        parts.append(table(c.table.to_dict("records"), source(c)))
        parts.append(f"<p class='note'>Stopped by: {fmt(c.summary['stop'])}.</p>")
        parts.append(_inert_note(lin, s))

    parts.append("<h2 id='evaluation'>Evaluation bouts</h2>")
    parts.append(_bouts_figure(ev, e["unit"]))
    parts.append(table(ev.table.to_dict("records"), source(ev)))
    if "convergence" in arts:
        parts.append(_convergence_section(arts["convergence"]))
    return head, parts


def _convergence_section(art) -> str:
    """Tolerance against the bout length, mean and spread over the patterns (the walker study's Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = art.summary
    n, m, sd = np.array(c["n_steps"]), np.array(c["h_mean"]), np.array(c["h_std"])
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.errorbar(n, m, yerr=sd, fmt="o-", capsize=3)
    for p, g in art.table.groupby("pattern"):
        ax.plot(g["n_steps"], g["h"], ".", color="grey", alpha=0.5)
    ax.set_xscale("log")
    ax.set_xlabel("steps a bout must survive")
    ax.set_ylabel(f"max. tolerable disturbance ({c['unit']})")
    ax.grid(alpha=0.3)
    rows = [
        {"steps": int(k), "mean h": a, "std h": b, "mean / longest": r, "std / mean": q}
        for k, a, b, r, q in zip(n, m, sd, c["relative_to_longest"] or [float("nan")] * len(n), c["spread_relative"])
    ]
    return (
        "<h2 id='convergence'>Convergence in the bout length</h2>"
        + figure(
            fig,
            f"Tolerance against the bout length: mean and spread over the random patterns (grey: each "
            f"pattern), like the study's Fig. 5. Source: {source(art)}",
        )
        + table(rows, source(art))
    )


def build_html(run, overrides: list[str] | None = None) -> str:
    """The run's report page: its study's, where its study builds one, else the core's sections."""
    if run.plugin is not None and run.plugin.report is not None:
        return run.plugin.report(run, overrides)
    s, arts = run.study, run.artifacts
    lc = arts["limit_cycle"]
    parts = [f"<h1>Walking-controller study: {html.escape(s.robot.name)}</h1>"]
    parts.append(
        table(
            [
                {
                    "robot": s.robot.name,
                    "controller": s.controller.name,
                    "inputs": s.controller.inputs,
                    "disturbance": s.disturbance.name,
                    "design": s.design.name,
                    "engine": s.engine.name,
                    "evaluation": f"{s.evaluation.name} ({s.evaluation.n_steps} steps, {s.evaluation.patterns} "
                    f"pattern(s), seed {s.evaluation.seed})",
                }
            ]
        )
    )
    parts.append(run_note(s, overrides))
    tolerance_parts, detail_parts = controller_sections(run)
    parts += tolerance_parts
    L = lc.summary
    parts.append("<h2 id='limit-cycle'>Limit cycle</h2>")
    parts.append(table([{"state": r.state, "x* (post-impact)": r.x_star} for r in lc.table.itertuples()], source(lc)))
    parts.append(
        table(
            [
                {"quantity": k, "value": L[k]}
                for k in (
                    "period_s",
                    "speed_mps",
                    "step_length_m",
                    "step_width_m",
                    "positive_work_J",
                    "impact_loss_J",
                    "u_star",
                    "residual",
                    "iterations",
                )
            ],
            source(lc),
        )
    )
    parts += detail_parts
    parts.append(provenance(arts))
    return page(f"{s.robot.name} study", parts)


def write_report(run, path: Path, overrides: list[str] | None = None) -> Path:
    """Write the report atomically and return its path."""
    path = Path(path)
    atomic_write_bytes(path, build_html(run, overrides).encode("utf-8"))
    return path
