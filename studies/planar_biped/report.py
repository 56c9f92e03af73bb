"""The report of a gait study (planar biped, virtual constraints): our numbers beside the study's.

Sections: the designed gait and the satisfaction of every constraint, the optimizer's
convergence, the evaluation law's limit cycle, steps before falling on step and sloped
terrain (with the study's row for the same gait), the periodic efficiency table, and the
provenance of every artifact.
"""

from __future__ import annotations

import html

import numpy as np

from reports.elements import figure, fmt, page, provenance, run_note, source, table

from .findings import finding_rows
from .gait_design import unmet_text
from .published import GIVEN, STAT_KEYS, STUDY_EFFICIENCY, STUDY_STEPS, gait_name


def _ratio(ours, theirs) -> str:
    if ours is None or theirs is None or not np.isfinite(ours) or theirs == 0:
        return "-"
    return f"{ours / theirs:.2f}"


def _history_figure(art) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = art.summary.get("history") or []
    if not h:
        return "<p class='note'>(no optimizer history)</p>"
    ev = [r["evaluation"] for r in h]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3))
    ax[0].plot(ev, [r["cost"] for r in h], ".-")
    ax[0].set_xlabel("simulated steps")
    ax[0].set_ylabel("cost")
    ax[1].semilogy(ev, [max(r["max_violation"], 1e-16) for r in h], ".-")
    ax[1].set_xlabel("simulated steps")
    ax[1].set_ylabel("max. constraint violation")
    for a in ax:
        a.grid(alpha=0.3)
    return figure(
        fig, f"Gait optimization: cost and largest constraint violation at each cost evaluation. Source: {source(art)}"
    )


def _trace_figure(art) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = art.summary.get("trace")
    if not tr:
        return ""
    t = np.asarray(tr["t"])
    momentum = tr.get("angular_momentum") or []
    fig, ax = plt.subplots(1, 4 if momentum else 3, figsize=(16 if momentum else 12, 3))
    ax[0].plot(tr["swing_foot_x"], tr["swing_foot_z"])
    ax[0].set_xlabel("swing foot x (m, from the stance foot)")
    ax[0].set_ylabel("swing foot z (m)")
    for name, q in tr["joints"].items():
        ax[1].plot(t, q, label=name)
    ax[1].set_xlabel("t (s)")
    ax[1].set_ylabel("joint angle (rad)")
    ax[1].legend(fontsize=7)
    for name, u in tr["torques"].items():
        ax[2].plot(t, np.asarray(u), label=name)
    ax[2].set_xlabel("t (s)")
    ax[2].set_ylabel("joint torque (N m)")
    ax[2].legend(fontsize=7)
    if momentum:
        ax[3].plot(t, momentum)
        ax[3].set_xlabel("t (s)")
        ax[3].set_ylabel("angular momentum about\nthe stance foot (kg m^2/s)")
    for a in ax:
        a.grid(alpha=0.3)
    return figure(
        fig,
        "One step of the limit cycle (evaluation law): swing-foot path, joint angles and torques"
        f"{', angular momentum about the stance foot' if momentum else ''}. Source: {source(art)}",
    )


def _steps_figure(art) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = art.table
    fig, ax = plt.subplots(figsize=(6, 3))
    for kind, g in t.groupby("kind", sort=False):
        ax.plot(np.arange(len(g)), np.sort(g["steps"].to_numpy()), "o-", ms=3, label=kind)
    ax.set_yscale("log")
    ax.set_xlabel("terrain (sorted by steps)")
    ax.set_ylabel("steps before falling")
    ax.grid(alpha=0.3)
    ax.legend()
    return figure(fig, f"Steps before falling on each terrain. Source: {source(art)}")


def _replay_figure(art) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = art.summary.get("replay")
    if not r:
        return ""
    rows = art.table[art.table["kind"] == "replay"]  # its per-step minimum angular momentum and impact loss
    per_step = len(rows) == 1 and "per_step_min_angular_momentum" in rows
    fig, ax = plt.subplots(1, 4 if per_step else 2, figsize=(16 if per_step else 9, 3))
    ax[0].plot(r["foot_x"], r["foot_z"], ".-")
    ax[0].step(r["terrain_x"], r["terrain_z"], where="post", color="0.5", lw=0.8)
    ax[0].set_xlabel("x (m)")
    ax[0].set_ylabel("stance foot height (m)")
    ax[1].plot(np.arange(1, len(r["speed"]) + 1), r["speed"], ".-")
    ax[1].set_xlabel("step")
    ax[1].set_ylabel("speed (m/s)")
    if per_step:
        steps = np.arange(1, len(r["speed"]) + 1)
        ax[2].plot(steps, rows["per_step_min_angular_momentum"].iloc[0], ".-")
        ax[2].set_xlabel("step")
        ax[2].set_ylabel("min. angular momentum about\nthe stance foot (kg m^2/s)")
        ax[3].plot(steps, rows["per_step_impact_loss_J"].iloc[0], ".-")
        ax[3].set_xlabel("step")
        ax[3].set_ylabel("energy lost at impact (J)")
    for a in ax:
        a.grid(alpha=0.3)
    return figure(
        fig,
        f"Replayed course ({html.escape(str(r['file']))}): footholds on the course, walking speed"
        f"{', minimum angular momentum about the stance foot and impact energy loss' if per_step else ''} per step. "
        f"Source: {source(art)}",
    )


def report(run, overrides: list[str] | None = None) -> str:
    """The gait run's page: the design and its constraints, the optimizer, the evaluation law's limit cycle, the
    terrain trials and the efficiency table beside the study's, provenance."""
    s, arts = run.study, run.artifacts
    gd, lc, te, ef = arts["gait_design"], arts["limit_cycle"], arts["terrain_evaluation"], arts["efficiency"]
    gait = gait_name(gd.summary)
    tcfg = s.evaluation.terrain
    parts = [
        f"<h1>Gait study: {html.escape(s.robot.name)}, {html.escape(s.design.name)} "
        f"({'the study&#39;s ' + gait if gait != GIVEN else gait})</h1>",
        table(
            [
                {
                    "robot": s.robot.name,
                    "controller": s.controller.name,
                    "design": s.design.name,
                    "evaluation law": s.robot_params.law,
                    "phase start (tau = 0 at)": {"impact": "each step's impact", "designed": "the gait's theta_min"}[
                        s.robot_params.phase_start
                    ],
                    "engine": f"{s.engine.name} {fmt(dict(s.engine.settings))}",
                    "terrains": f"{tcfg.n_terrains} x {', '.join(tcfg.kinds)}, up to {tcfg.max_steps} steps, seed "
                    "{tcfg.seed}",
                }
            ]
        ),
        run_note(s, overrides),
    ]
    unmet = unmet_text(gd.table, s.design.gait)
    if unmet:
        what = "The gait design stopped" if s.design.gait.optimize else "The gait as given (not optimized) lies"
        parts.append(
            f"<p class='note'><b>{what} outside its constraints:</b> "
            f"{html.escape(unmet)} (design.gait.constraint_tolerance = "
            f"{s.design.gait.constraint_tolerance:g}; {html.escape(gd.summary['status'])}). Every figure "
            f"below is of this gait as it is, not of a gait its constraints admit: read them as "
            f"such, and see 'Gait design' for every constraint.</p>"
        )

    # ---- steps before falling
    st = te.summary["statistics"]
    parts.append("<h2 id='steps'>Steps before falling</h2>")
    rows = []
    for kind, ours in st.items():
        theirs = STUDY_STEPS.get((kind, gait))
        row = {"terrain": kind, "gait": gait}
        for i, k in enumerate(STAT_KEYS):
            row[f"{k} (ours)"] = ours[k]
            row[f"{k} (study)"] = theirs[i] if theirs else "-"
        row["mean ours / study"] = _ratio(ours["mean"], theirs[0] if theirs else None)
        row["trials"] = ours["trials"]
        row["falls by reason"] = ours.get("reasons") or "-"
        row["min. angular momentum about the stance foot, per step: median, lowest (kg m^2/s)"] = (
            f"{ours['median_step_min_angular_momentum']:.3g}, {ours['min_angular_momentum']:.3g}"
            if "min_angular_momentum" in ours
            else "-"
        )
        row["energy lost at impact, mean per step (J)"] = ours.get("mean_impact_loss_J", "-")
        rows.append(row)
    parts.append(table(rows, source(te)))
    parts.append(
        f"<p class='note'>Evaluation wall time {te.summary['evaluation_wall_s']:.1f} s on {te.summary['workers']} "
        f"worker process(es), {te.summary['steps_total']} simulated steps ({te.summary['steps_per_second']:.0f} "
        "steps/s). "
        f"The study's trials were capped at 10,000 steps over 50 terrains each; ours at {tcfg.max_steps} over "
        f"{tcfg.n_terrains}. Sloped terrain: the landing height is the course's height where the foot lands "
        f"(a step is retaken when the foot lands past an edge); the swing foot is not checked against risers "
        f"before it lands.</p>"
    )
    parts.append(_steps_figure(te))
    parts.append(_replay_figure(te))

    # ---- efficiency
    parts.append("<h2 id='efficiency'>Periodic efficiency J0 (J/m) under a constant step change</h2>")
    erows = []
    for r in ef.table.itertuples():
        theirs = STUDY_EFFICIENCY.get(round(float(r.step_change_m), 3), {}).get(gait, "-")
        ours = r.J0_J_per_m if r.stable else None
        erows.append(
            {
                "step change (m)": r.step_change_m,
                f"{gait} (ours)": ours if ours is not None else "unstable",
                f"{gait} (study)": "unstable" if theirs is None else theirs,
                "ours / study": _ratio(ours, theirs if isinstance(theirs, float) else None),
                "max |Floquet|": r.max_floquet,
                "speed (m/s)": r.speed_mps,
                "walks onto it from flat ground": "yes" if r.walks_onto_it else "no",
                "orbit found by": r.found_by or "-",
                "note": r.note or "",
            }
        )
    parts.append(table(erows, source(ef)))
    parts.append(
        "<p class='note'>J0 here is the positive joint work per step over the step length (motor torque times "
        "motor speed equals joint torque times joint speed; negative work is not recovered). The study's J0 "
        "integrates &lt;motor torque, motor speed&gt;; its model is MARLO's, ours a MARLO-like five-link biped "
        "with chosen segment masses and inertias (conf/robot/planar_biped.yaml), so absolute values differ; "
        "the comparison that carries over is between gaits. An orbit is stable when "
        "its largest Floquet multiplier is below 1; 'walks onto it': 30 steps up (or down) the staircase from the "
        "flat orbit stay up, and Newton starts from where they end; otherwise the orbit is followed from the flat "
        "one by continuation. 'unstable': no stable periodic orbit found at that change.</p>"
    )

    # ---- design
    g = gd.summary
    parts.append("<h2 id='design'>Gait design</h2>")
    parts.append(
        table(
            [
                {
                    "gait": gait,
                    "started from": g.get("started_from", "controller.nominal"),
                    "status": g["status"],
                    "cost": g["cost"],
                    "J0 (J/m, design law)": g["J0_J_per_m"],
                    "max. constraint violation": g["max_violation"],
                    "|P(x0) - x0| (design law)": g["periodicity_residual"],
                    "peak motor torque over the trace (N m)": g["peak_motor_torque_Nm"],
                    "simulated steps": g["simulated_steps"],
                    "optimizer time (s)": g["optimizer_seconds"],
                    "gradient threads": g.get("gradient_threads", "not recorded"),
                    "period (s)": g["period_s"],
                    "speed (m/s)": g["speed_mps"],
                    "step length (m)": g["step_length_m"],
                    "phase range theta_min, theta_max (rad)": g["u"][-2:],
                    "solver": g["solver"],
                }
            ],
            source(gd),
        )
    )
    parts.append("<h3>Constraints at the solution</h3>")
    parts.append(
        "<p class='note'>Path constraints are imposed at the midpoints of equal phase cells "
        "(design.gait.constraint_points; not at tau = 0 or 1, studies/planar_biped/gait_design.py); the peak motor "
        "torque above is over every trace sample, so it can "
        "exceed the limit between grid points.</p>"
    )
    parts.append(table(gd.table.to_dict("records"), source(gd)))
    beta = g["u"][:-2]  # u = [beta, theta_min, theta_max]
    M = len(beta) // 4
    parts.append("<h3>Bezier coefficients beta (columns 2..M; alpha0, alpha1 are re-fitted after every impact)</h3>")
    parts.append(
        table(
            [
                {"output": o, **{f"k={k + 2}": beta[i * M + k] for k in range(M)}}
                for i, o in enumerate(("LA_st", "LA_sw", "KA_st", "KA_sw"))
            ],
            source(gd),
        )
    )
    parts.append(_history_figure(gd))

    # ---- limit cycle
    L = lc.summary
    parts.append(f"<h2 id='limit-cycle'>Limit cycle under the evaluation law ({html.escape(L['law'])})</h2>")
    parts.append(
        table(
            [
                {
                    "period (s)": L["period_s"],
                    "speed (m/s)": L["speed_mps"],
                    "step length (m)": L["step_length_m"],
                    "J0 (J/m)": L["J0_J_per_m"],
                    "impact loss (J)": L["impact_loss_J"],
                    "max |Floquet|": L["max_floquet"],
                    "|P(x) - x|": L["residual"],
                }
            ],
            source(lc),
        )
    )
    parts.append(_trace_figure(lc))
    parts.append(provenance(arts))
    return page(f"{s.robot.name} gait study", parts)


def run_results(run) -> dict:
    """What a gait run's ``summary.json`` holds for its sweep index (``Study.results``)."""
    arts = run.artifacts
    gd, lc, te = arts["gait_design"].summary, arts["limit_cycle"].summary, arts["terrain_evaluation"].summary
    eff = arts["efficiency"].table
    return {
        "disturbance": "terrain",
        "h": None,
        "unit": None,
        "gains_from": run.study.design.name,
        "closed_loop_max_multiplier": lc["max_floquet"],
        "period_s": lc["period_s"],
        "speed_mps": lc["speed_mps"],
        "gait": {
            "robust": gd["robust"],
            "optimized": gd["optimized"],
            "J0_design_J_per_m": gd["J0_J_per_m"],
            "max_violation": gd["max_violation"],
            # the constraints the design missed (worst first; "" when it is feasible)
            "unmet": unmet_text(arts["gait_design"].table, run.study.design.gait),
            "status": gd["status"],
            "J0_J_per_m": lc["J0_J_per_m"],
            "statistics": te["statistics"],
            "evaluation_wall_s": te["evaluation_wall_s"],
            "max_steps": run.study.evaluation.terrain.max_steps,
            "efficiency": [
                {"step_change_m": r.step_change_m, "J0_J_per_m": r.J0_J_per_m, "stable": bool(r.stable)}
                for r in eff.itertuples()
            ],
        },
    }


def sweep_tables(jobs: list[dict]) -> str:
    """Steps-to-fall and efficiency tables over the gait jobs of a sweep, ours beside the study's."""
    rows, eff, gaits = [], {}, []
    named = [(res, gait_name(res["gait"])) for res in jobs if res.get("gait")]
    for res, name in named:
        g = res["gait"]
        # jobs of the same gait (a sweep over friction or the law, say) are told apart by the overrides they differ in
        same = [set(r.get("job_overrides") or []) for r, n in named if n == name]
        own = [o for o in res.get("job_overrides") or [] if not all(o in other for other in same)]
        label = name if len(same) == 1 else f"{name} ({' '.join(own) or 'same overrides'})"
        gaits.append(label)
        for kind, st in g["statistics"].items():
            theirs = STUDY_STEPS.get((kind, name))
            row = {"terrain": kind, "gait": label, "design": res["design"]}
            for i, k in enumerate(STAT_KEYS):
                row[f"{k} (ours)"] = st[k]
                row[f"{k} (study)"] = theirs[i] if theirs else "-"
            row["trials"] = st["trials"]
            # a job indexed before the index kept the unmet constraints: not known
            row["design within its constraints"] = (
                "not recorded" if "unmet" not in g else f"no: {g['unmet']}" if g["unmet"] else "yes"
            )
            rows.append(row)
        for e in g["efficiency"]:
            eff.setdefault(round(e["step_change_m"], 3), {})[label] = e["J0_J_per_m"] if e["stable"] else None
    if not rows:
        return ""
    erows = []
    study_name = {label: name for label, (_, name) in zip(gaits, named)}
    for change, ours in eff.items():
        row = {"step change (m)": change}
        for label in gaits:
            o, t = ours.get(label, "-"), STUDY_EFFICIENCY.get(change, {}).get(study_name[label], "-")
            row[f"{label} (ours)"] = "unstable" if o is None else o
            row[f"{label} (study)"] = "unstable" if t is None else t
        erows.append(row)
    return (
        "<h2>Gait study: steps before falling</h2>"
        + table(rows)
        + "<h2>Gait study: periodic efficiency J0 (J/m)</h2>"
        + table(erows)
        + "<p class='note'>Study values: Griffin and Grizzle (spec section 5). Our J0 is positive joint work per "
        "distance on a MARLO-like model, see each job's report.</p>" + finding_checks(rows, eff, gaits)
    )


def finding_checks(rows: list[dict], eff: dict, gaits: list[str]) -> str:
    """The study's finding checked on the sweep's gaits (``findings.finding_rows``), as a table with its legend."""
    checks = finding_rows(rows, eff, gaits)
    if not checks:
        return ""
    return (
        "<h2>Gait study: the study's finding, checked</h2>"
        + table(checks)
        + "<p class='note'>Computed from the tables above. The study's finding: S_4cm survives far longer than "
        "Nominal and NS_4cm on both terrain types (the issue asks for at least 10x Nominal's mean steps), "
        "Nominal is the most efficient on flat ground, and S_4cm pays for its robustness with energy. Rows "
        "marked 'no' are where ours and the study's differ.</p>"
    )
