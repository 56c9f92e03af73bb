"""The walker study's report page and sweep tables: the run's tolerance beside the study's, its gait beside the
study's targets, one step traced, the energy and linear-model analyses, provenance."""

from __future__ import annotations

import html
from dataclasses import asdict

import numpy as np

from pipeline.evaluation import departure_kind
from reports.elements import figure, fmt, page, provenance, run_note, source, table
from reports.html import controller_sections

from .findings import _energy_by_level, _n_capped, finding_rows, study_energy_rows
from .gait import swing_hip_settling
from .published import FAMILIES, FLOQUET_GSN_LQR, LEG_M, PUSHOFF_WORK_AT, REDUCED_RMS_ERROR, published, variant

PHASES = {0: ("double support", "#f4c7a1"), 1: ("foot flat", "#cfe3f7"), 2: ("on the toe", "#d8efcf")}


def _shade(ax, t, phase):
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or phase[i] != phase[start]:
            ax.axvspan(t[start], t[min(i, len(t) - 1)], color=PHASES[int(phase[start])][1], lw=0)
            start = i


def _trace_figures(tr, art, origin: str = "mid-stance") -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    t, ph = tr["t"].to_numpy(), tr["phase"].to_numpy()
    legend = [Patch(color=c, label=n) for n, c in PHASES.values()]
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for a in ax:
        _shade(a, t, ph)
        a.grid(alpha=0.3)
    for name, label in (
        ("q_ankle_pitch", "ankle pitch (stance)"),
        ("q_ankle_roll", "ankle roll (stance)"),
        ("q_hip_flexion", "hip flexion"),
        ("q_toe_pitch", "toe pitch (heel rise)"),
        ("q_trailing_pitch", "trailing ankle plantarflexion"),
    ):
        ax[0].plot(t, tr[name], label=label)
    ax[0].set_ylabel("angle (rad)")
    ax[0].legend(handles=ax[0].get_legend_handles_labels()[0] + legend, fontsize=7, ncol=3)
    for name in ("ankle_pitch", "ankle_roll", "hip", "trailing_ankle_pitch"):
        ax[1].plot(t, tr[f"torque_{name}"], label=name.replace("_", " "))
    ax[1].set_ylabel("joint torque (N m)")
    ax[1].legend(fontsize=7, ncol=4)
    ax[2].plot(t, tr["grf_z"], label="ground reaction, vertical (total)")
    ax[2].plot(t, tr["heel_fz"], label="stance heel (foot flat)")
    ax[2].plot(t, tr["trailing_toe_fz"], label="trailing toe (double support)")
    ax[2].set_ylabel("force (N)")
    ax[2].set_xlabel(f"time from {origin} (s)")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    return figure(
        fig,
        f"One step of the gait, {origin} to {origin} (the strike swaps the legs: angles are those of "
        "the leg in each role), shaded by phase. Torques are the low-level laws' (spec section 2); forces "
        f"come from the constrained dynamics. Source: {source(art)}",
    )


def _timeline(tr, art, origin: str = "mid-stance") -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, ph = tr["t"].to_numpy(), tr["phase"].to_numpy()
    fig, ax = plt.subplots(figsize=(9, 1.2))
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or ph[i] != ph[start]:
            name, color = PHASES[int(ph[start])]
            end = t[min(i, len(t) - 1)]
            ax.barh(0, end - t[start], left=t[start], color=color, edgecolor="k")
            ax.text(0.5 * (t[start] + end), 0, name, ha="center", va="center", fontsize=8)
            start = i
    ax.set_yticks([])
    ax.set_xlabel(f"time from {origin} (s)")
    fig.tight_layout()
    return figure(fig, f"Phase timeline of one step. Source: {source(art)}")


def report(run, overrides: list[str] | None = None) -> str:
    """The walker run's page: its tolerance, the study's figures beside it, its gait, a traced step, the
    controller's linearization, gains and bouts, energy and linear analyses, provenance."""
    s, arts = run.study, run.artifacts
    lc, gt = arts["limit_cycle"], arts["gait_trace"]
    L = lc.summary
    tgt = L["targets"]
    controller = controller_sections(run)
    parts = [
        f"<h1>3-D walker (Kim &amp; Collins): the {html.escape(L['gait'])} gait</h1>",
        table(
            [
                {
                    "robot": s.robot.name,
                    "gait": L["gait"],
                    "hip PD (N m/rad, N m s/rad)": f"{s.robot_params.hip_kp:g}, {s.robot_params.hip_kd:g}",
                    "ankle spring k_ank, theta0": f"{s.robot_params.ankle_stiffness:g} N m/rad, "
                    "{s.robot_params.ankle_rest_angle:g} rad",
                    "engine": f"{s.engine.name} {fmt(dict(s.engine.settings))}",
                }
            ]
        ),
        run_note(s, overrides),
    ]
    parts.append(
        table(
            [
                {
                    "controller": s.controller.name,
                    "inputs": s.controller.inputs,
                    "decided at": s.controller.section,
                    "disturbance": s.disturbance.name,
                    "design": s.design.name,
                    "evaluation": f"{s.evaluation.name} ({s.evaluation.n_steps} steps, {s.evaluation.patterns} "
                    "pattern(s), "
                    f"seed {s.evaluation.seed}; bouts on "
                    f"{fmt(run.study.evaluation.engine_settings.get(s.engine.name, {})) or 'engine.settings'})",
                }
            ]
        )
    )
    parts += controller[0]
    parts.append(_study_comparison(run))
    parts.append("<h2 id='gait'>The gait beside the study's targets</h2>")
    rows = [
        {"quantity": "speed (m/s)", "ours": L["speed_mps"], "target (study)": tgt["speed_mps"]},
        {"quantity": "step length (m)", "ours": L["step_length_m"], "target (study)": tgt["step_length_m"]},
        {"quantity": "step width (m)", "ours": L["step_width_m"], "target (study)": tgt["step_width_m"]},
    ]
    for r in rows:
        r["ours / target"] = f"{r['ours'] / r['target (study)']:.4f}"
    parts.append(table(rows, source(lc)))
    u = dict(zip(L["inputs"], L["u_star"]))
    hs = swing_hip_settling(gt.table, u["hip_flexion_target"], L["period_s"])
    crossing = (
        f"crosses phi_hf at {100 * hs['first_on_target']:.0f} % of the step period from the strike, overshoots "
        f"{hs['overshoot_rad']:.3f} rad, "
        if hs["first_on_target"] is not None
        else "does not cross phi_hf, "
    )
    band = f"2 % of its {hs['excursion_rad']:.2f} rad swing"
    settling = (
        crossing
        + (
            f"stays within {band} from {100 * hs['settled']:.0f} % on"
            if hs["settles"]
            else f"is still outside {band} at the strike"
        )
        + f", {hs['error_at_strike_rad']:+.4f} rad off at the strike (spec: settled within 90 % of the stance "
        "period, read as the step period)"
    )
    parts.append(
        table(
            [
                {"quantity": k, "value": v}
                for k, v in (
                    ("swing hip on its target", settling),
                    ("period (s)", L["period_s"]),
                    ("phase durations (s)", L["phase_durations_s"]),
                    ("heel rose", L["heel_rose"]),
                    ("positive work per step by joint (J)", L["positive_work_by_joint_J"]),
                    ("positive work per actuator (J)", L["positive_work_J"]),
                    ("impact loss (J)", L["impact_loss_J"]),
                    ("largest |Floquet multiplier| (uncontrolled)", L["max_floquet"]),
                    ("|Floquet multipliers|", L["floquet_abs"]),
                    ("phi_hf (rad)", u["hip_flexion_target"]),
                    ("phi_ha (rad)", u["hip_abduction"]),
                    ("tau_p (N m)", u["pushoff_torque"]),
                    ("fixed point (section state)", dict(zip(lc.table["state"], lc.table["x_star"]))),
                    (
                        "search: max residual, steps simulated, seconds",
                        (L["residual"], L["evaluations"], L["search_s"]),
                    ),
                )
            ],
            source(lc),
        )
    )
    parts.append(
        "<p class='note'>The spec's nested search (fixed point inside an outer search on phi_hf and tau_p) is solved "
        "as one least-squares system that also sets phi_ha for the step width (studies/walker3d/gait.py). "
        "tau_p comes out of that search; with our chosen ankle spring (k_ank, theta0) and hip gains it is small, "
        "and it is negative at the slow speed: the spring and the hip then supply more than the gait loses, which "
        "differs from the study's positive push-off offset.</p>"
    )
    tr = gt.table
    parts.append("<h2 id='trace'>One step</h2>")
    # the traced step runs from the controller's section: the strike's (just after the impact) or mid-stance
    origin = "heel strike" if L.get("section") == "strike" else "mid-stance"
    parts.append(_timeline(tr, gt, origin))
    parts.append(_trace_figures(tr, gt, origin))
    parts += controller[1]
    if "energy" in arts:
        parts.append(_energy_section(arts["energy"], s))
    if "linear_analysis" in arts:
        parts.append(_linear_section(arts["linear_analysis"], s.controller.section))
    parts.append(provenance(arts))
    return page(f"{s.robot.name} gait", parts)


def _study_comparison(run) -> str:
    """Our tolerance beside the study's for this run's family, disturbance, design and model variant."""
    s, arts = run.study, run.artifacts
    e = arts["evaluate"].summary
    which = variant(asdict(s.robot_params))
    design = "lqr" if e["gains_from"] == "lqr" else "cmaes"
    theirs = published(s.controller.name, s.disturbance.name, design, which)
    scale, unit = (
        (100.0 / LEG_M, "% leg length") if e["unit"] == "m" else (1.0, e["unit"])
    )  # heights and steps down in % leg
    row = {
        "family": s.controller.name,
        "model": which,
        "disturbance": s.disturbance.name,
        "gains": design,
        f"ours ({unit})": e["h_mean"] * scale,
        f"study ({unit})": "-" if theirs is None else theirs * scale,
        "ours / study": "-" if not theirs else f"{e['h_mean'] / theirs:.2f}",
        "ours, held-out patterns": _held_out_cell(e.get("held_out"), scale),
        "closed-loop max |Floquet| ours": e["closed_loop_max_multiplier"],
        "gait sensitivity norm ours": e.get("gait_sensitivity_norm", float("nan")),
    }
    if design == "lqr" and which == "normal" and s.controller.name in FLOQUET_GSN_LQR:
        row["max |Floquet| study (LQR)"], row["gait sensitivity norm study (LQR)"] = FLOQUET_GSN_LQR[s.controller.name]
    if "regression" in arts:  # the reduced-order law: its regression's error beside the study's
        row["regression RMS error ours"] = f"{100 * arts['regression'].summary['rms_error_relative']:.1f} %"
        row["regression RMS error study"] = f"about {100 * REDUCED_RMS_ERROR:.1f} %"
        row["sensors"] = ", ".join(arts["regression"].summary["sensors"])
    where = {
        "strike": "at heel strike (the state just before the impact)",
        "midstance": "at mid-stance",
        "per_input": "each at its own time (push-off and the roll law at heel strike, the others at mid-stance)",
    }[s.controller.section]
    note = (
        "<p class='note'>The study's figures: docs/studies/walker3d.md, section 7; ground height in % of the "
        f"{LEG_M} m leg (hip to sole). This run decides its inputs {where} (the study: push-off and ankle roll just "
        "after heel strike, the others at mid-stance); the model's unstated parameters are ours "
        "(conf/robot/walker3d.yaml). A dash: the study gives no figure for this case. The study's reduced-order "
        "push-off is its one-gain law on the eversion rate at heel strike (our default sensor); with other sensors "
        "ours is a different law.</p>"
    )
    return "<h2 id='study'>Beside the study</h2>" + table([row], f"evaluate artifact {arts['evaluate'].key}") + note


def _kept_gait(d: dict | None) -> str:
    """The sweep table's word on ``undisturbed_departure``: keeps the designed gait, leaves it (period-2), falls."""
    kind = departure_kind(d)
    if kind == "falls":
        return f"falls in step {d['steps'] + 1}"
    return {"-": "-", "keeps": "keeps the gait", "leaves": "leaves the gait", "period-2": "leaves the gait (period-2)"}[
        kind
    ]


def _held_out_cell(h: dict | None, scale: float) -> str:
    """mean +- sd (n) of the tolerance on the held-out patterns, or '-' when none were run (``h``: the evaluate
    summary's held_out entry, or the sweep summary's mean/std/n); 'at least' where a search met no fall up to the
    cap (the figure then a lower bound)."""
    if not h:
        return "-"
    mean, std, n = (h["h_mean"], h["h_std"], len(h["patterns"])) if "h_mean" in h else (h["mean"], h["std"], h["n"])
    k = _n_capped(h)
    return (
        ("at least " if k else "")
        + f"{mean * scale:.2f} ± {std * scale:.2f} ({n}"
        + (f"; no fall up to the cap on {k})" if k else ")")
    )


def sweep_tables(jobs: list[dict]) -> str:
    """The walker study's tolerance table over a sweep's jobs: per family (and model variant, gait,
    disturbance), LQR (CMA-ES generation 0 when CMA-ES ran) and CMA-ES beside the study's, the ratio,
    the wall time of each stage; and a bar chart of the tolerances like the study's Fig. 6."""

    def ratio(ours, theirs) -> str:
        ok = ours is not None and theirs and bool(np.isfinite(ours))
        return f"{ours / theirs:.2f}" if ok else "-"

    rows = []
    for res in jobs:
        w = res.get("walker_control")
        if not w:
            continue
        scale, unit = (
            (100.0 / LEG_M, "% leg") if w["unit"] == "m" else (1.0, w["unit"])
        )  # heights and steps down in % leg
        lqr_t = published(w["family"], w["disturbance"], "lqr", w["variant"])
        cma_t = published(w["family"], w["disturbance"], "cmaes", w["variant"])
        cma = w["h"] if w["gains_from"] == "cmaes" else None
        regression = w.get("seed_from") == "regression"  # a reduced-order law: its seed is the regression, not LQR
        if regression:
            lqr_t = None
        floquet_gsn = (
            FLOQUET_GSN_LQR.get(w["family"]) if w["gains_from"] == "lqr" and w["variant"] == "normal" else None
        )
        rows.append(
            {
                "family": w["family"],
                "decided at": w.get("section", "-"),
                "model": w["variant"],
                "disturbance": f"{w['disturbance']} ({unit})",
                "LQR ours": "-" if regression else _seed_cell(w["h_lqr"], scale),
                "LQR study": "-" if lqr_t is None else lqr_t * scale,
                "LQR ours / study": "-" if not lqr_t or w["h_lqr"] is None else f"{w['h_lqr'] / lqr_t:.2f}",
                "regression ours": _seed_cell(w["h_lqr"], scale) if regression else "-",
                "CMA-ES ours": "-" if cma is None else cma * scale,
                "CMA-ES study": "-" if cma_t is None else cma_t * scale,
                "CMA-ES ours / study": "-" if (cma is None or not cma_t) else f"{cma / cma_t:.2f}",
                "LQR held-out": "-" if regression else _held_out_cell(w.get("held_out_lqr"), scale),
                "regression held-out": _held_out_cell(w.get("held_out_lqr"), scale) if regression else "-",
                "CMA-ES held-out": "-" if cma is None else _held_out_cell(w.get("held_out"), scale),
                "CMA-ES generations": w["generations"] or "-",
                "CMA-ES seed": "-" if w.get("cmaes_seed") is None else w["cmaes_seed"],
                "fall just beyond ours": "; ".join(
                    (w.get("fall_beyond") or [])
                    + (
                        [f"no fall up to evaluation.max_magnitude on {w['capped']} pattern(s)"]
                        if w.get("capped")
                        else []
                    )
                )
                or "-",
                "max |Floquet| ours": w.get("max_floquet", float("nan")),
                "GSN ours": w.get("gsn", float("nan")),
                # the study's are of its LQR gains at the normal speed (the same gain under either disturbance)
                "max |Floquet| study (LQR)": "-" if floquet_gsn is None else floquet_gsn[0],
                "max |Floquet| ours / study": "-"
                if floquet_gsn is None
                else ratio(w.get("max_floquet"), floquet_gsn[0]),
                "GSN study (LQR)": "-" if floquet_gsn is None else floquet_gsn[1],
                "GSN ours / study": "-" if floquet_gsn is None else ratio(w.get("gsn"), floquet_gsn[1]),
                "undisturbed": _kept_gait(w.get("undisturbed")),
                "wall time (s): linearize, lqr, cmaes, evaluate": ", ".join(
                    f"{w['wall_s'][k]:.1f}" if w["wall_s"].get(k) is not None else "-"
                    for k in ("linearize", "lqr", "cmaes", "evaluate")
                ),
                "artifacts": res.get("artifacts", {}).get("evaluate", "-"),
                "job": "-" if res.get("job_num") is None else res["job_num"],
            }
        )
    if not rows:
        return ""
    if len({r["CMA-ES seed"] for r in rows}) < 2:  # the column tells replicate jobs apart; else it is noise
        for r in rows:
            del r["CMA-ES seed"]
    if all(r["regression ours"] == "-" for r in rows):  # no reduced-order law among the jobs
        for r in rows:
            del r["regression ours"], r["regression held-out"]
    if all(r["max |Floquet| study (LQR)"] == "-" for r in rows):  # no LQR job the study gives these for
        for r in rows:
            for k in ("max |Floquet| study (LQR)", "max |Floquet| ours / study", "GSN study (LQR)", "GSN ours / study"):
                del r[k]
    order = {f: i for i, f in enumerate(FAMILIES)}
    rows.sort(key=lambda r: (r["model"], r["disturbance"], order.get(r["family"], 99)))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({(r["model"], r["disturbance"]) for r in rows})
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 3.4), squeeze=False)
    for ax, (model, dist) in zip(axes[0], groups):
        g = [r for r in rows if (r["model"], r["disturbance"]) == (model, dist)]
        xs = np.arange(len(g))
        num = lambda v: v if isinstance(v, float) else np.nan  # noqa: E731
        ax.bar(xs - 0.3, [num(r["LQR ours"]) for r in g], 0.2, label="LQR ours", color="tab:blue")
        ax.bar(xs - 0.1, [num(r["LQR study"]) for r in g], 0.2, label="LQR study", color="tab:blue", alpha=0.35)
        ax.bar(xs + 0.1, [num(r["CMA-ES ours"]) for r in g], 0.2, label="CMA-ES ours", color="tab:orange")
        ax.bar(xs + 0.3, [num(r["CMA-ES study"]) for r in g], 0.2, label="CMA-ES study", color="tab:orange", alpha=0.35)
        ax.set_xticks(xs, [r["family"] for r in g], rotation=20)
        ax.set_title(f"{model}: {dist}")
        ax.set_ylabel("max. tolerable disturbance")
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].legend(fontsize=8)
    return (
        "<h2 id='walker-table'>3-D walker: maximum tolerable disturbance per controller family</h2>"
        + table(rows)
        + figure(fig, "Tolerance per family, ours beside the study's (like its Fig. 6); a missing bar: no figure.")
        + "<p class='note'>Study values: Kim and Collins (docs/studies/walker3d.md section 7); ground height in % of "
        "the "
        f"{LEG_M} m leg, hip to sole (the range of the patch heights). LQR ours: the LQR gain's tolerance on the same "
        "random pattern (CMA-ES generation 0 when CMA-ES ran); for a reduced-order law the seed is the regression's "
        "gain instead, in the regression columns. Decided at: the Poincare section the inputs are "
        "decided at (strike: just before the heel strike's impact; per_input: each input at its own time); the study "
        "decides push-off and ankle roll just "
        "after heel strike, the others at mid-stance. Fall just beyond ours: how the bout at the smallest magnitude "
        "found to fail ended, per pattern (of the gains evaluated: CMA-ES's when it ran), and at which step; 'swing "
        "foot did not clear the ground': the swing leg ended its swing before its sole rose above the landing patch "
        "(the study's push-off controller failed this way at its largest disturbances). Undisturbed: from x* over "
        "the bout length, whether the closed loop keeps the gait it was designed around (its step period within "
        "0.1 ms of the gait's) or leaves it for another (period-2: a limp); a gain that is not linearly stable "
        "leaves it from integration error alone, and its tolerance is then the other gait's. Held-out: the same "
        "gains on random patterns no design saw (evaluation.holdout_patterns; mean ± sd over n patterns): CMA-ES "
        "tunes its gain on the evaluation's own pattern, so its figure there is partly that pattern's. Artifacts: "
        "the evaluate stage's key; job: the row of the jobs table above with the job's overrides, every artifact "
        "key behind the row and its report (each number with its config and provenance). Max |Floquet| and GSN "
        "study: the study's LQR figures at the normal speed, beside LQR jobs of that gait.</p>" + finding_checks(jobs)
    )


def _seed_cell(h: float | None, scale: float):
    """The seed's tolerance on the design's pattern, or why there is none: design.cmaes.stable_only refused it."""
    return "refused: not linearly stable (stable_only)" if h is None else h * scale


def finding_checks(jobs: list[dict]) -> str:
    """The study's findings checked on a sweep's walker jobs (``findings.finding_rows``), as a table with its legend."""
    checks = finding_rows(jobs)
    if not checks:
        return ""
    return (
        "<h2 id='walker-findings'>3-D walker: the study's findings, checked</h2>"
        + table(checks)
        + "<p class='note'>Computed from the table above. The study's findings (docs/studies/walker3d.md section 7; "
        "the "
        "issue's figures to reach): push-off is the best single-input family for both disturbances at both speeds, "
        "with LQR and with CMA-ES, tolerating at least twice what foot placement does (the spec: at least 2x the "
        "others), and CMA-ES improves on LQR for every family; and neither the largest closed-loop Floquet "
        "multiplier nor the gait sensitivity norm ranks the tolerances (ours: Spearman's rank correlation over "
        "the families, of the gains the jobs evaluated, with its exact two-sided p-value; 'no' where p < 0.05; "
        "the study's from its published LQR figures). Study: its ratio where it gives both figures ('-' "
        "where not; its best single family where it gives two or more). Scored on the design's pattern: the "
        "tolerance on the pattern(s) the design was scored on (CMA-ES tunes its gains to them); on held-out "
        "patterns: the mean over patterns no design saw (evaluation.holdout_patterns). Runs: how many jobs each "
        "figure averages (jobs differing in the CMA-ES seed alone), with their range where more than one; setting: "
        "the overrides that set a group apart from the sweep's other jobs. CMA-ES over its seed on held-out "
        "patterns is judged pattern by pattern (both gains walk the same patterns): 'yes' only where the mean of "
        "CMA-ES's tolerance less the seed's exceeds twice its standard error over the patterns, 'within 2 "
        "standard errors' where it is higher by less (replicates' differences averaged per pattern first). "
        "A figure whose search met no fall up to evaluation.max_magnitude is a lower bound: a comparison "
        "with one is decided where every value the bound allows gives the same verdict (push-off's bound above "
        "foot placement's tolerance, say), and 'undecided' where not. Rows marked 'no', 'within 2 standard errors' "
        "or 'below 2x' are where ours "
        "and the study's differ.</p>"
    )


def _study_work_note(art, s) -> str:
    """Our push-off law's work per step beside the study's at its 2.9 % of the leg, where the study gives one."""
    which = variant(asdict(s.robot_params))
    if s.controller.name != "pushoff" or s.disturbance.name != "ground_height" or which not in PUSHOFF_WORK_AT:
        return ""
    m = PUSHOFF_WORK_AT["percent"] / 100.0 * LEG_M
    t = art.table
    at = t[np.isclose(t["magnitude"], m, rtol=0.01)]
    theirs = (
        f"The study's push-off law (LQR) used {PUSHOFF_WORK_AT[which]:g} J of positive work per step at "
        f"{PUSHOFF_WORK_AT['percent']:g} % of the leg ({m:.4f} m)"
    )
    if at.empty:
        return (
            f"<p class='note'>{theirs}; this run has no bout at that magnitude (<code>evaluation.energy_magnitudes="
            f"[{m:.4f}]</code> adds one).</p>"
        )
    walked = (
        "walked every step"
        if at["survived"].all()
        else f"fell (steps walked: {', '.join(str(int(n)) for n in at['steps'])})"
    )
    return (
        f"<p class='note'>{theirs}; ours ({s.design.name}) {at['work_total_J'].mean():.1f} J there, "
        f"{at['work_total_J'].mean() / PUSHOFF_WORK_AT[which]:.2f}x the study's (work per step over the steps walked; "
        f"the bout {walked}).</p>"
    )


def _energy_section(art, s) -> str:
    """Positive work per step (hip, ankle, total), speed and steps without heel rise against the
    disturbance magnitude, from none to the tolerance (like the study's Fig. 7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = _energy_by_level(art.table)
    hip, ankle = g["work_hip_J"], g["work_ankles_J"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.2))
    a1.plot(g["magnitude"], g["work_total_J"], "o-", label="total")
    a1.plot(g["magnitude"], hip, "s--", label="hip")
    a1.plot(g["magnitude"], ankle, "^--", label="ankles")
    a1.set_xlabel(f"disturbance magnitude ({art.summary['unit']})")
    a1.set_ylabel("positive work per step (J)")
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    a2.plot(g["magnitude"], g["speed_mps"], "o-", color="tab:green")
    a2.set_xlabel(f"disturbance magnitude ({art.summary['unit']})")
    a2.set_ylabel("speed (m/s)", color="tab:green")
    b2 = a2.twinx()
    b2.plot(g["magnitude"], 100 * g["no_heel_rise"], "s--", color="tab:purple")
    b2.set_ylabel("steps without heel rise (%)", color="tab:purple")
    a2.grid(alpha=0.3)
    rows = [
        {
            "magnitude": r.magnitude,
            "positive work per step (J)": r.work_total_J,
            "hip (J)": h,
            "ankles (J)": a,
            "speed (m/s)": r.speed_mps,
            "steps without heel rise (%)": 100 * r.no_heel_rise,
            "steps survived (mean)": r.steps,
            "bouts that walked every step": f"{float(r.survived):.0%}",
        }
        for (_, r), h, a in zip(g.iterrows(), hip, ankle)
    ]
    return (
        "<h2 id='energy'>Energy against the disturbance</h2>"
        + figure(
            fig,
            f"Work per step, speed and steps without heel rise from no disturbance to the tolerance (like "
            f"the study's Fig. 7) and at the magnitudes evaluation.energy_magnitudes names; work per step "
            f"is over the steps a bout walked (beyond the tolerance a bout may fall). Source: {source(art)}",
        )
        + table(rows, source(art))
        + _study_work_note(art, s)
        + _study_energy_table(art, s)
    )


def _study_energy_table(art, s) -> str:
    rows = study_energy_rows(art, s)
    if not rows:
        return ""
    return (
        "<h3>The study's energy findings (its Fig. 7), ours beside them</h3>"
        + table(rows, source(art))
        + f"<p class='note'>Ours: this run's {s.design.name} gain, the mean over the evaluation's patterns at each "
        "level, each level against the undisturbed one; work per step over the steps a bout walked. The study's: "
        "docs/studies/walker3d.md, section 7 (which design it measured them with it does not say).</p>"
    )


def _linear_section(art, section: str) -> str:
    """The linear_analysis stage's figures, headed with the section its linear model is at: the family's own
    (mid-stance for a per-input law, whose whole-step model runs from mid-stance), where the spec puts them all at
    mid-stance."""
    a = art.summary
    where = (
        "at heel strike (this family's section, the state just before the impact; the study's analyses are at "
        "mid-stance)"
        if section == "strike"
        else "at mid-stance"
    )
    rows = [
        {"input": k.split("|")[0], "disturbance": k.split("|")[1], "alignment |cos|": v}
        for k, v in a["alignment"].items()
    ]
    ranges = [{"input": k, "linear range (input units)": v} for k, v in a["linear_range"].items()]
    return (
        f"<h2 id='linear'>Linear-model analyses {where}</h2>"
        + f"<p class='note'>Centre-of-mass states {', '.join(a['com_states'])}; angles weighted {a['angle_weight']:g}x "
        f"against rates. Condition number of the centre-of-mass controllability matrix [B, A B, A^2 B]: "
        f"{a['controllability_condition']:.4g}.</p>" + table(rows, source(art)) + table(ranges, source(art))
    )
