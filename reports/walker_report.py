"""The report of a walker3d run: its gait beside the study's targets, one step traced, provenance."""
from __future__ import annotations

import html
import time
from pathlib import Path

import numpy as np

PHASES = {0: ("double support", "#f4c7a1"), 1: ("foot flat", "#cfe3f7"), 2: ("on the toe", "#d8efcf")}


def _shade(ax, t, phase):
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or phase[i] != phase[start]:
            ax.axvspan(t[start], t[min(i, len(t) - 1)], color=PHASES[int(phase[start])][1], lw=0)
            start = i


def _trace_figures(tr, art, figure, source) -> str:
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
    for name, label in (("q_ankle_pitch", "ankle pitch (stance)"), ("q_ankle_roll", "ankle roll (stance)"),
                        ("q_hip_flexion", "hip flexion"), ("q_toe_pitch", "toe pitch (heel rise)"),
                        ("q_trailing_pitch", "trailing ankle plantarflexion")):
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
    ax[2].set_xlabel("time from mid-stance (s)")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    return figure(fig, "One step of the gait, mid-stance to mid-stance (the strike swaps the legs: angles are those of "
                       "the leg in each role), shaded by phase. Torques are the low-level laws' (spec section 2); forces "
                       f"come from the constrained dynamics. Source: {source(art)}")


def _timeline(tr, art, figure, source) -> str:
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
    ax.set_xlabel("time from mid-stance (s)")
    fig.tight_layout()
    return figure(fig, f"Phase timeline of one step. Source: {source(art)}")


def build_walker_html(run, overrides, css, table, fmt, source, figure, provenance) -> str:
    s, arts = run.study, run.artifacts
    lc, gt = arts["limit_cycle"], arts["gait_trace"]
    L = lc.summary
    tgt = L["targets"]
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{s.robot.name} gait</title>"
             f"<style>{css}</style></head><body>",
             f"<h1>3-D walker (Kim &amp; Collins): the {html.escape(L['gait'])} gait</h1>",
             table([{"robot": s.robot.name, "gait": L["gait"],
                     "hip PD (N m/rad, N m s/rad)": f"{s.robot_params.hip_kp:g}, {s.robot_params.hip_kd:g}",
                     "ankle spring k_ank, theta0": f"{s.robot_params.ankle_stiffness:g} N m/rad, {s.robot_params.ankle_rest_angle:g} rad",
                     "engine": f"{s.engine.name} {fmt(dict(s.engine.settings))}"}]),
             f"<p class='note'>Command-line overrides: <code>{html.escape(' '.join(overrides or []) or '(none)')}</code>. "
             f"Generated {time.strftime('%Y-%m-%d %H:%M:%S')}. Artifact store: <code>{html.escape(str(Path(s.store).resolve()))}</code>. "
             "walker3d has no once-per-step controller family yet, so the run stops after its limit cycle.</p>"]
    parts.append("<h2 id='gait'>The gait beside the study's targets</h2>")
    rows = [{"quantity": "speed (m/s)", "ours": L["speed_mps"], "target (study)": tgt["speed_mps"]},
            {"quantity": "step length (m)", "ours": L["step_length_m"], "target (study)": tgt["step_length_m"]},
            {"quantity": "step width (m)", "ours": L["step_width_m"], "target (study)": tgt["step_width_m"]}]
    for r in rows:
        r["ours / target"] = f"{r['ours'] / r['target (study)']:.4f}"
    parts.append(table(rows, source(lc)))
    u = dict(zip(L["inputs"], L["u_star"]))
    parts.append(table([{"quantity": k, "value": v} for k, v in (
        ("period (s)", L["period_s"]), ("phase durations (s)", L["phase_durations_s"]), ("heel rose", L["heel_rose"]),
        ("positive work per step by joint (J)", L["positive_work_by_joint_J"]),
        ("positive work per actuator (J)", L["positive_work_J"]), ("impact loss (J)", L["impact_loss_J"]),
        ("largest |Floquet multiplier| (uncontrolled)", L["max_floquet"]), ("|Floquet multipliers|", L["floquet_abs"]),
        ("phi_hf (rad)", u["hip_flexion_target"]), ("phi_ha (rad)", u["hip_abduction"]), ("tau_p (N m)", u["pushoff_torque"]),
        ("fixed point (section state)", dict(zip(lc.table["state"], lc.table["x_star"]))),
        ("search: max residual, steps simulated, seconds", (L["residual"], L["evaluations"], L["search_s"])))], source(lc)))
    parts.append("<p class='note'>The spec's nested search (fixed point inside an outer search on phi_hf and tau_p) is solved "
                 "as one least-squares system that also sets phi_ha for the step width (pipeline/walker_stages.py). "
                 "tau_p comes out of that search; with our chosen ankle spring (k_ank, theta0) and hip gains it is small, "
                 "and it is negative at the slow speed: the spring and the hip then supply more than the gait loses, which "
                 "differs from the study's positive push-off offset.</p>")
    tr = gt.table
    parts.append("<h2 id='trace'>One step</h2>")
    parts.append(_timeline(tr, gt, figure, source))
    parts.append(_trace_figures(tr, gt, figure, source))
    parts.append(provenance(arts))
    parts.append("</body></html>")
    return "\n".join(parts)
