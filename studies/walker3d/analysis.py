"""The walker study's analyses on the linear model at the controller's section (spec section 6): alignment of
each input's effect on the centre of mass with each disturbance's, the controllability condition number on the
centre-of-mass states, and each input's linear range."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd

from pipeline.orchestration import StageDef
from pipeline.stages import fixed_state, input_index, input_scale, u_full
from pipeline.store import Artifact
from plants import ROBOTS

log = logging.getLogger("pipeline")

# the centre-of-mass states of the section and how angles weigh against rates in the study's analyses
COM_STATES = ("ankle_roll", "ankle_pitch_rate", "ankle_roll_rate")
COM_ANGLE_WEIGHT = 13.5
LINEAR_RANGE_TOLERANCE = 0.1  # the study's: B within 10 % of the small-perturbation B


def stage_linear_analysis(ctx, lc: Artifact, lin: Artifact) -> tuple[pd.DataFrame, dict]:
    """The study's analyses on the linear model at the section (docs/studies/walker3d.md section 6), for this
    family's inputs: how each input's effect on the centre-of-mass states aligns with each disturbance's
    (angles weighted against rates by ``COM_ANGLE_WEIGHT``, vectors normalised); the condition
    number of the centre-of-mass controllability matrix [B, A B, A^2 B] on those states; each input's
    linear range (the largest perturbation whose central-difference B column stays within 10 % of the
    small-perturbation one, on a grid of doublings from a hundredth of the input's scale)."""
    s = ctx.study
    robot = ROBOTS[s.robot.name]
    states = list(s.state_names)
    rows_s = [states.index(n) for n in COM_STATES]
    weight = np.array([COM_ANGLE_WEIGHT if not n.endswith("_rate") else 1.0 for n in COM_STATES])
    A, B, W = lin.matrix("A"), lin.matrix("B"), lin.matrix("W")
    inputs, dists = list(s.controller.inputs), list(robot.disturbance_names)

    def unit(v):
        v = weight * v[rows_s]
        n = np.linalg.norm(v)
        return v / n if n > 0 else v

    table_rows = []
    for j, name in enumerate(inputs):
        for k, d in enumerate(dists):
            table_rows.append(
                {"kind": "alignment", "input": name, "with": d, "value": float(abs(unit(B[:, j]) @ unit(W[:, k])))}
            )
    C = np.hstack([B, A @ B, A @ A @ B])[rows_s] * weight[:, None]
    sv = np.linalg.svd(C, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    # linear range of each input
    sm, x_star, u0 = ctx.step_map, fixed_state(lc), u_full(lc)
    index, scale = input_index(s), input_scale(s)
    w0 = sm.zero_disturbance()
    ranges = {}
    for j, name in enumerate(inputs):
        b0 = B[:, j]
        good = 0.0
        delta = 0.01 * scale[j]
        for _ in range(16):
            cols = []
            for sign in (1.0, -1.0):
                u = u0.copy()
                u[index[j]] += sign * delta
                xn, info = sm.step(x_star, u, w0)
                cols.append(xn if info.ok else None)
            if cols[0] is None or cols[1] is None:
                break
            bd = (cols[0] - cols[1]) / (2 * delta)
            if np.linalg.norm(bd - b0) > LINEAR_RANGE_TOLERANCE * np.linalg.norm(b0):
                break
            good, delta = delta, 2.0 * delta
        ranges[name] = good
        table_rows.append({"kind": "linear_range", "input": name, "with": "", "value": good})
    table_rows.append({"kind": "controllability_condition", "input": ",".join(inputs), "with": "", "value": cond})
    summary = {
        "alignment": {f"{r['input']}|{r['with']}": r["value"] for r in table_rows if r["kind"] == "alignment"},
        "controllability_condition": cond,
        "linear_range": ranges,
        "com_states": list(COM_STATES),
        "angle_weight": COM_ANGLE_WEIGHT,
    }
    log.info(
        "linear analysis: centre-of-mass controllability condition %.3g; linear range %s",
        cond,
        ", ".join(f"{k} {v:.3g}" for k, v in ranges.items()),
    )
    return pd.DataFrame(table_rows), summary


LINEAR_ANALYSIS = StageDef("linear_analysis", 2, ("studies.walker3d.analysis", "pipeline.stages"))


def after_linearize(ctx, lc: Artifact, lin: Artifact) -> None:
    """The study's linear analyses, as a stage of every walker run (their inputs and scales are in linearize's key)."""
    ctx.stage(
        LINEAR_ANALYSIS,
        {"linear_range_tolerance": LINEAR_RANGE_TOLERANCE},
        {"linearize": lin},
        lambda k: stage_linear_analysis(ctx, lc, lin),
    )
