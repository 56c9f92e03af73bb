"""The generic stages: limit cycle -> linearize -> LQR (-> regression) -> CMA-ES -> evaluate, energy, convergence.

Each stage is a function of the stage context (``pipeline.orchestration.StageContext``: the validated
config and the step map) and its upstream artifacts, returning (table, summary); the orchestration
stores it under a key that hashes exactly those inputs.
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from types import SimpleNamespace

import numpy as np
import pandas as pd

from plants import ROBOTS, ConfigError, RecordsSteps
from plants.contract import closed_loop_input

from .design import EvaluationSpec, run_cmaes
from .disturbances import disturbance_matrix
from .evaluation import (
    Policy,
    capped_counts,
    capped_text,
    departure_text,
    floquet_multipliers,
    gait_sensitivity,
    held_out_patterns,
    how_it_ended,
    run_bout,
    tolerance,
    undisturbed_departure,
)
from .limit_cycle import fixed_point
from .registry import DISTURBANCES
from .schema import StudyConfig
from .sections import section_law
from .store import Artifact, ArtifactStore, matrix_table

log = logging.getLogger("pipeline")


def input_index(study: StudyConfig) -> list[int]:
    """The robot's indices of the controller's inputs."""
    names = study.robot_inputs
    return [names.index(n) for n in study.controller.inputs]


def _full_input(study: StudyConfig, u: np.ndarray) -> np.ndarray:
    full = np.zeros(len(study.robot_inputs))
    full[input_index(study)] = u
    return full


def u_full(lc: Artifact) -> np.ndarray:
    """The robot's whole input vector on the limit cycle (the inputs not controlled stay there)."""
    return np.asarray(lc.summary["u_full"], float)


def u_star(study: StudyConfig, lc: Artifact) -> np.ndarray:
    """u* of the controlled inputs: the controller's nominal, or the limit cycle's (nominal: null)."""
    return u_full(lc)[input_index(study)]


def law_limits(study: StudyConfig, lc: Artifact) -> list[tuple[float, float]]:
    """The clip (low, high) of each controlled input in its own units: ``controller.limits`` as written, or, with
    ``controller.limits_about: nominal``, those offsets added to this gait's u*."""
    limits = [tuple(map(float, p)) for p in study.input_limits]
    if study.controller.limits_about == "absolute":
        return limits
    return [(float(v) + lo, float(v) + hi) for v, (lo, hi) in zip(u_star(study, lc), limits)]


def check_nominal_within_limits(study: StudyConfig, lc: Artifact) -> None:
    """u* of every controlled input inside ``controller.limits``, else a ConfigError naming the input and limits that
    would hold it: a law clipped below its own nominal cannot hold the gait it is designed around (the limit cycle
    stays in the store). Limits about u* (``limits_about: nominal``) hold it by construction (the schema checks)."""
    u, limits = u_star(study, lc), law_limits(study, lc)
    bad = [i for i, (v, (lo, hi)) in enumerate(zip(u, limits)) if not lo <= v <= hi]
    if not bad:
        return
    fixed = [
        (v - 0.5 * (hi - lo), v + 0.5 * (hi - lo)) if i in bad else (lo, hi)
        for i, (v, (lo, hi)) in enumerate(zip(u, limits))
    ]
    names = study.controller.inputs
    raise ConfigError(
        "controller.limits: the gait's "
        + "; ".join(f"{names[i]} u* = {u[i]:.6g} lies outside [{limits[i][0]:g}, {limits[i][1]:g}]" for i in bad)
        + ", so the law could not hold the gait it is designed around. Limits of the same width about u* would be "
        "controller.limits=[" + ",".join(f"[{lo:.4g},{hi:.4g}]" for lo, hi in fixed) + "], or keep the limits as "
        "offsets from u* with controller.limits_about=nominal"
    )


def input_scale(study: StudyConfig) -> np.ndarray:
    c = study.controller
    return np.ones(len(c.inputs)) if c.input_scale is None else np.asarray(c.input_scale, float)


def fixed_state(art: Artifact) -> np.ndarray:
    return art.table["x_star"].to_numpy(float)


# ---- stages ------------------------------------------------------------------------------------
def stage_limit_cycle(ctx) -> tuple[pd.DataFrame, dict]:
    s = ctx.study
    u_all = _full_input(s, np.array(s.controller.nominal))
    fp = fixed_point(
        ctx.step_map,
        ctx.step_map.robot.x_guess(),
        u_all,
        ctx.step_map.zero_disturbance(),
        s.limit_cycle.tolerance,
        s.limit_cycle.max_iterations,
        s.limit_cycle.fd_step,
    )
    table = pd.DataFrame({"state": list(s.state_names), "x_star": fp.x, "x_next": fp.x + 0.0})
    i = fp.info
    summary = {
        "residual": fp.residual,
        "iterations": fp.iterations,
        "residual_history": fp.history,
        "period_s": i.period,
        "speed_mps": i.speed,
        "step_length_m": i.step_length,
        "step_width_m": i.step_width,
        "positive_work_J": i.positive_work,
        "impact_loss_J": i.impact_loss,
        "u_star": list(s.controller.nominal),
        "inputs": list(s.controller.inputs),
        "u_full": u_all.tolist(),
    }
    log.info(
        "limit cycle: |P(x) - x| = %.2e after %d Newton iterations; period %.6f s, speed %.4f m/s",
        fp.residual,
        fp.iterations,
        i.period,
        i.speed,
    )
    return table, summary


def closed_loop_eigenvalues(study: StudyConfig, lin: Artifact, K: np.ndarray) -> np.ndarray:
    """Floquet multipliers of the closed loop u = u* - K (x - x*) on the linear model, largest modulus first."""
    return section_law(study.controller.section).multipliers(robot_of(study), input_index(study), lin, K)


def robot_of(study: StudyConfig):
    """The study's robot (cheap: plants are built only by the engines)."""
    return ROBOTS[study.robot.name](study.robot_params)


def stage_linearize(ctx, lc: Artifact) -> tuple[pd.DataFrame, dict]:
    s = ctx.study
    robot = ROBOTS[s.robot.name]
    x_star = fixed_state(lc)
    index, inputs, dists = input_index(s), list(s.controller.inputs), list(robot.disturbance_names)
    lin, extra = section_law(s.controller.section).linearize(
        ctx.step_map, x_star, u_full(lc), index, s.linearize.fd_step, input_scale(s)
    )
    if lin.halving_change > s.linearize.halving_tolerance:
        raise RuntimeError(
            f"linearization is not converged in its step: halving linearize.fd_step={s.linearize.fd_step:g} "
            f"changed [A B W] by {lin.halving_change:.2e} (relative) > linearize.halving_tolerance="
            f"{s.linearize.halving_tolerance:g}; tighten the engine's accuracy or change the step"
        )
    states = list(s.state_names)
    tables = [
        matrix_table("A", lin.A, states, states),
        matrix_table("B", lin.B, states, inputs),
        matrix_table("W", lin.W, states, dists),
    ]
    tables += [matrix_table(name, M, rows, cols) for name, M, rows, cols in extra]
    table = pd.concat(tables, ignore_index=True)
    eig = floquet_multipliers(lin.A, lin.B, np.zeros((lin.B.shape[1], lin.A.shape[0])))
    summary = {
        "fd_step": s.linearize.fd_step,
        "halving_change": lin.halving_change,
        "open_loop_multipliers_abs": np.abs(eig).tolist(),
        "open_loop_max_multiplier": float(np.abs(eig[0])),
    }
    log.info(
        "linearized: open-loop largest Floquet multiplier %.4f (halving change %.1e)", abs(eig[0]), lin.halving_change
    )
    return table, summary


def stage_lqr(ctx, lin: Artifact) -> tuple[pd.DataFrame, dict]:
    s = ctx.study
    R = np.asarray(s.design.lqr.R, float) / input_scale(s) ** 2  # R per input, in units of its typical size
    K = section_law(s.controller.section).gain(robot_of(s), input_index(s), lin, np.asarray(s.design.lqr.Q, float), R)
    eig = closed_loop_eigenvalues(s, lin, K)
    table = matrix_table("K", K, list(s.controller.inputs), list(s.state_names))
    summary = {
        "Q": s.design.lqr.Q,
        "R": s.design.lqr.R,
        "R_scaled": R.tolist(),
        "closed_loop_multipliers_abs": np.abs(eig).tolist(),
        "closed_loop_max_multiplier": float(np.abs(eig[0])),
    }
    log.info("LQR: closed-loop largest Floquet multiplier %.4f", abs(eig[0]))
    return table, summary


def evaluation_spec(ctx, lc: Artifact) -> EvaluationSpec:
    s = ctx.study
    return EvaluationSpec(
        robot=s.robot.name,
        robot_params=ctx.robot_params(),
        engine=s.engine.name,
        engine_settings=ctx.eval_engine_settings(),
        disturbance=s.disturbance.name,
        evaluation=asdict(s.evaluation),
        x_star=tuple(fixed_state(lc)),
        u_star=tuple(u_star(s, lc)),
        input_index=tuple(input_index(s)),
        limits=tuple(law_limits(s, lc)),
        u_base=tuple(u_full(lc)),
    )


def policy(study: StudyConfig, lc: Artifact, K: np.ndarray) -> Policy:
    """The once-per-step law u = clip(u* - K (x - x*)) of this study around its limit cycle."""
    return Policy(
        fixed_state(lc), u_star(study, lc), K, tuple(law_limits(study, lc)), np.array(input_index(study)), u_full(lc)
    )


def sensor_mask(study: StudyConfig) -> np.ndarray | None:
    """K's entries the law may use: a reduced-order law's sensors' columns, the law's own structure's (a law decided
    at several sections: each input on the state where it is decided), or None for full-state feedback."""
    c = study.controller
    structure = section_law(c.section).mask(robot_of(study), input_index(study))
    if c.sensors is None:
        return structure
    states = list(study.state_names)
    mask = np.zeros((len(c.inputs), len(states)), bool)
    mask[:, [states.index(n) for n in c.sensors]] = True
    return mask if structure is None else mask & structure


def stage_regression(ctx, lc: Artifact, lqr: Artifact) -> tuple[pd.DataFrame, dict]:
    """The reduced-order law's first design: run the full-state LQR law of the same inputs on disturbed bouts,
    and fit its commands u* - K (x - x*) by least squares on the sensors' deviations alone."""
    s, r = ctx.study, ctx.study.design.regression
    sm = ctx.eval_step_map
    K_full = lqr.matrix("K")
    law = policy(s, lc, K_full)
    states = list(s.state_names)
    cols = [states.index(n) for n in s.controller.sensors]
    dist = DISTURBANCES[s.disturbance.name]
    lo, hi = np.array(law_limits(s, lc)).T
    X, U = [], []
    for pattern in range(r.patterns):
        W = disturbance_matrix(
            dist, sm.robot.disturbance_names, dist.unit_pattern(r.seed, pattern, r.n_steps), r.magnitude
        )
        x = law.x_star.copy()
        for w in W:
            X.append(x - law.x_star)
            U.append(-K_full @ (x - law.x_star))  # the full-state law's command (before its limits)
            u = closed_loop_input(x, law.x_star, law.u_star, K_full, lo, hi, law.input_index, law.u_base)
            x, info = sm.step(x, u, w)
            if not info.ok:
                break
    X, U = np.array(X), np.array(U)
    G, *_ = np.linalg.lstsq(X[:, cols], U, rcond=None)  # U ~ X_s G, i.e. du = -K_s dx_s with K_s = -G^T
    K = np.zeros_like(K_full)
    K[:, cols] = -G.T
    resid = U - X[:, cols] @ G
    rms_error = float(np.sqrt(np.mean(resid**2)) / max(np.sqrt(np.mean(U**2)), 1e-300))
    table = matrix_table("K", K, list(s.controller.inputs), states)
    summary = {
        "samples": len(X),
        "rms_error_relative": rms_error,
        "sensors": list(s.controller.sensors),
        "K_full": K_full.tolist(),
        "magnitude": r.magnitude,
        "patterns": r.patterns,
    }
    log.info(
        "regression of the full-state law on %s: %d samples, RMS error %.1f %% of the command",
        ", ".join(s.controller.sensors),
        len(X),
        100 * rms_error,
    )
    return table, summary


def stage_cmaes(
    ctx, store: ArtifactStore, key: str, lc: Artifact, lqr: Artifact, lin: Artifact
) -> tuple[pd.DataFrame, dict]:
    """``lin``: the linearization the LQR gain came from (in the stage's key through lqr's), for stable_only."""
    s = ctx.study
    K0 = lqr.matrix("K")

    def stable(K_flat):  # the designed gait linearly stable under u = u* - K (x - x*)
        return float(np.max(np.abs(closed_loop_eigenvalues(s, lin, np.reshape(K_flat, K0.shape))))) < 1.0

    result = run_cmaes(
        evaluation_spec(ctx, lc),
        K0,
        s.design.cmaes,
        store.path("cmaes", key, ".ckpt.pkl"),
        s.executor,
        log.info,
        sensor_mask(s),
        admissible=stable if s.design.cmaes.stable_only else None,
    )
    table = pd.DataFrame(result["history"])
    best = result["best"]
    K = np.asarray(best["K"]).reshape(K0.shape)
    summary = {
        "K": K.tolist(),
        "inputs": list(s.controller.inputs),
        "states": list(s.state_names),
        "h_best": best["h"],
        "f_best": best["f"],
        "best_generation": best["generation"],
        "generations": int(table["generation"].max()),
        "stop": result["stop"],
    }
    return table, summary


def gain_of(art: Artifact) -> np.ndarray:
    """The gain K a design stage's artifact holds."""
    return art.matrix("K") if art.stage in ("lqr", "regression") else np.asarray(art.summary["K"])


def _held_out(ctx, lc: Artifact, K: np.ndarray) -> dict:
    """h of gain K on the evaluation's held-out patterns: mean, spread, per pattern, and how each first failure "
    "ended."""
    s = ctx.study
    dist = DISTURBANCES[s.disturbance.name]
    results = tolerance(ctx.eval_step_map, policy(s, lc, K), dist, s.evaluation, held_out_patterns(dist, s.evaluation))
    h = [r.magnitude for r in results]

    def ended(r):
        failed = [b for m, b in r.trials if not b.survived and m == r.first_failure]
        return how_it_ended(failed[0].reason, failed[0].outcome.value, failed[0].steps) if failed else "-"

    return {
        "patterns": [r.pattern for r in results],
        "h_mean": float(np.mean(h)),
        "h_std": float(np.std(h)),
        "h_per_pattern": h,
        "fall_beyond": [ended(r) for r in results],
        "capped": [bool(r.capped) for r in results],
    }


def _warn_capped(s, summary: dict) -> None:
    """A warning where a tolerance search met no fall up to ``evaluation.max_magnitude``: its figure is the largest
    magnitude tried, a lower bound, not a tolerance (a disturbance that barely acts on the model does this: a
    lateral impulse at the strike on the hinge-toe walker, whose double support takes it)."""
    capped = capped_counts(summary)
    if capped:
        log.warning(
            "evaluate: no fall at any magnitude tried up to evaluation.max_magnitude = %g %s on %s: those "
            "figures (the largest magnitude tried, at or below it) are lower bounds, not tolerances; raise "
            "evaluation.max_magnitude, or check that the "
            "%s acts on this model",
            s.evaluation.max_magnitude,
            summary["unit"],
            capped_text(capped),
            s.disturbance.name,
        )


def stage_evaluate(
    ctx, lc: Artifact, lin: Artifact, gains: Artifact, seed: Artifact | None = None
) -> tuple[pd.DataFrame, dict]:
    """The tolerance of the design's gains on the evaluation's patterns, bout by bout; with
    ``evaluation.holdout_patterns``, also on patterns no design saw, for these gains and for the gains CMA-ES
    started from (``seed``: the LQR or regression artifact)."""
    s = ctx.study
    K = gain_of(gains)
    law = policy(s, lc, K)
    results = tolerance(ctx.eval_step_map, law, DISTURBANCES[s.disturbance.name], s.evaluation)
    sensitivity = gait_sensitivity(ctx.step_map, law)
    rows = []
    for r in results:
        for m, bout in r.trials:
            rows.append(
                {
                    "pattern": r.pattern,
                    "magnitude": m,
                    "steps": bout.steps,
                    "survived": bout.survived,
                    "outcome": bout.outcome.value,
                    "reason": bout.reason,
                    "speed_mps": bout.speed,
                    **{f"work_{j}_J": w for j, w in bout.positive_work.items()},
                }
            )
    table = pd.DataFrame(rows)
    h = [r.magnitude for r in results]
    # Work per step at the largest survived magnitude of each pattern.
    at_h = [
        next(b for m, b in reversed(r.trials) if b.survived and m == r.magnitude)
        for r in results
        if r.trials[0][1].survived
    ]
    work = (
        {j: float(np.mean([b.positive_work.get(j, np.nan) for b in at_h])) for j in ROBOTS[s.robot.name].joint_names}
        if at_h
        else {}
    )
    eig = closed_loop_eigenvalues(s, lin, K)
    summary = {
        "h_mean": float(np.mean(h)),
        "h_std": float(np.std(h)),
        "h_per_pattern": h,
        "first_failure": [r.first_failure for r in results],
        "capped": [r.capped for r in results],
        "unit": DISTURBANCES[s.disturbance.name].unit,
        "gains_from": gains.stage,
        "K": K.tolist(),
        "closed_loop_max_multiplier": float(np.abs(eig[0])),
        "positive_work_at_h_J": work,
        "gait_sensitivity_norm": sensitivity["norm"] if sensitivity else float("nan"),
        "gait_sensitivity": sensitivity,  # the norm's parts: each step's period change, the disturbed step's term
        # undisturbed from x* over the bout length on the bouts' engine: does the loop keep the designed gait?
        "undisturbed": undisturbed_departure(ctx.eval_step_map, law, s.evaluation.n_steps),
        "bouts": len(rows),
        "n_steps": s.evaluation.n_steps,
    }
    if held_out_patterns(DISTURBANCES[s.disturbance.name], s.evaluation):
        summary["held_out"] = _held_out(ctx, lc, K)
        if seed is not None:
            summary["held_out_seed"] = {"gains_from": seed.stage, **_held_out(ctx, lc, gain_of(seed))}
        log.info(
            "evaluate: on %d held-out patterns, %s gains %.4g +- %.2g %s%s",
            len(summary["held_out"]["patterns"]),
            gains.stage,
            summary["held_out"]["h_mean"],
            summary["held_out"]["h_std"],
            summary["unit"],
            ""
            if seed is None
            else f"; {seed.stage} gains {summary['held_out_seed']['h_mean']:.4g} "
            f"+- {summary['held_out_seed']['h_std']:.2g}",
        )
    log.info(
        "evaluate (%s gains): maximum tolerable %s %.4g %s over %d pattern(s), %d bouts",
        gains.stage,
        s.disturbance.name,
        np.mean(h),
        summary["unit"],
        len(h),
        len(rows),
    )
    _warn_capped(s, summary)
    if summary["undisturbed"]["left_gait"]:
        log.warning(
            "evaluate: undisturbed from x*, the closed loop %s: its tolerance is not the designed gait's",
            departure_text(summary["undisturbed"]),
        )
    return table, summary


def stage_energy(ctx, lc: Artifact, gains: Artifact, ev: Artifact) -> tuple[pd.DataFrame, dict]:
    """Positive work per step by joint, speed and the share of steps without heel rise at magnitudes from
    0 to the tolerance h (the study's Fig. 7) and at ``evaluation.energy_magnitudes``, on the evaluation's
    patterns; one bout per level and pattern (levels in order of magnitude). Work per step is over the steps
    a bout walked: beyond h a bout may fall (``survived``)."""
    s = ctx.study
    sm = ctx.eval_step_map
    K = gain_of(gains)
    law = policy(s, lc, K)
    dist = DISTURBANCES[s.disturbance.name]
    h = ev.summary["h_mean"]
    channels = sm.robot.disturbance_names
    rows = []
    magnitudes = sorted(
        {float(m) for m in np.linspace(0.0, h, s.evaluation.energy_levels)}
        | {float(m) for m in s.evaluation.energy_magnitudes}
    )
    for level, m in enumerate(magnitudes):
        for pattern in range(s.evaluation.patterns):
            W = disturbance_matrix(
                dist, channels, dist.unit_pattern(s.evaluation.seed, pattern, s.evaluation.n_steps), m
            )
            row = {"level": level, "magnitude": float(m), "pattern": pattern}
            if isinstance(sm, RecordsSteps) and "heel_rose" in sm.record_names:  # per-step records: heel rise too
                steps, status, reason, rec = sm.bout_records(
                    law.x_star, law.x_star, law.u_star, law.K, law.limits, law.input_index, W, law.u_base
                )
                col = {name: k for k, name in enumerate(sm.record_names)}
                mean = (lambda name: float(rec[:, col[name]].mean())) if steps else (lambda name: np.nan)
                row.update(
                    steps=steps, survived=steps == len(W), speed_mps=mean("speed"), no_heel_rise=1.0 - mean("heel_rose")
                )
                for j in sm.robot.joint_names:
                    row[f"work_{j}_J"] = mean(f"work_{j}")
            else:
                b = run_bout(sm, law, W)
                row.update(
                    steps=b.steps,
                    survived=b.survived,
                    speed_mps=b.speed,
                    no_heel_rise=np.nan,
                    **{f"work_{j}_J": w for j, w in b.positive_work.items()},
                )
            rows.append(row)
    table = pd.DataFrame(rows)
    work_cols = [c for c in table.columns if c.startswith("work_")]
    table["work_total_J"] = table[work_cols].sum(axis=1, min_count=1)  # a bout that walked no step has no work: NaN
    by_level = table.groupby("level").mean(numeric_only=True)
    summary = {
        "levels": len(magnitudes),
        "h": h,
        "unit": dist.unit,
        "total_work_J": by_level["work_total_J"].tolist(),
        "speed_mps": by_level["speed_mps"].tolist(),
        "survived": table.groupby("level")["survived"].mean().tolist(),
        "no_heel_rise": by_level["no_heel_rise"].tolist(),
        "magnitudes": by_level["magnitude"].tolist(),
    }
    log.info(
        "energy: positive work per step %.1f J at %.4g %s, %.1f J at %.4g %s (h = %.4g); speed %.3f -> %.3f m/s",
        summary["total_work_J"][0],
        magnitudes[0],
        dist.unit,
        summary["total_work_J"][-1],
        magnitudes[-1],
        dist.unit,
        h,
        summary["speed_mps"][0],
        summary["speed_mps"][-1],
    )
    return table, summary


def stage_convergence(ctx, lc: Artifact, gains: Artifact) -> tuple[pd.DataFrame, dict]:
    """The study's convergence test of the bout length: the maximum tolerable disturbance with bouts of
    each length in ``evaluation.convergence_steps`` on ``convergence_patterns`` random patterns (the gains
    evaluated), its mean and spread per length (the study's Fig. 5)."""
    s = ctx.study
    K = gain_of(gains)
    law = policy(s, lc, K)
    rows = []
    for n in s.evaluation.convergence_steps:
        cfg = SimpleNamespace(
            **{**asdict(s.evaluation), "n_steps": int(n), "patterns": s.evaluation.convergence_patterns}
        )
        for r in tolerance(ctx.eval_step_map, law, DISTURBANCES[s.disturbance.name], cfg):
            rows.append({"n_steps": int(n), "pattern": r.pattern, "h": r.magnitude, "bouts": len(r.trials)})
    table = pd.DataFrame(rows)
    g = table.groupby("n_steps")["h"]
    mean, std = g.mean(), g.std(ddof=0)
    last = float(mean.iloc[-1])
    summary = {
        "n_steps": [int(n) for n in mean.index],
        "h_mean": mean.tolist(),
        "h_std": std.tolist(),
        "relative_to_longest": (mean / last).tolist() if last > 0 else None,
        "spread_relative": (std / mean).tolist(),
        "unit": DISTURBANCES[s.disturbance.name].unit,
    }
    log.info("convergence: h %s over bout lengths %s", ", ".join(f"{v:.4g}" for v in mean), summary["n_steps"])
    return table, summary
