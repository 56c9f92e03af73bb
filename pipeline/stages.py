"""The stages (limit cycle -> linearize -> LQR -> CMA-ES -> evaluate) and their orchestration.

Each stage is a function of its slice of the validated config and its upstream
artifacts; its result is stored under a key hashing exactly those (``store.stage_key``).
A stage whose artifact exists is read, not recomputed, and the run says so.
"""
from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from plants import ROBOTS, ConfigError, make_robot
from plants.engines import make_step_map
from plants.hybrid import closed_loop_input

from .design import EvaluationSpec, lqr_gain, run_cmaes
from .disturbances import disturbance_matrix
from .evaluation import (Policy, capped_counts, capped_text, departure_text, floquet_multipliers, gait_sensitivity,
                         held_out_patterns, how_it_ended, initial_magnitude, run_bout, tolerance, undisturbed_departure)
from . import split
from .limit_cycle import Linearization, fixed_point, linearize
from .registry import DESIGNS, DISTURBANCES
from .schema import StudyConfig
from .store import Artifact, ArtifactStore, stage_key

log = logging.getLogger("pipeline")

# Bump a stage's version when its computation or its artifact's layout changes.
STAGE_VERSIONS = {"limit_cycle": 2, "linearize": 2, "lqr": 2, "regression": 1, "cmaes": 2, "evaluate": 3, "energy": 2, "convergence": 1, "linear_analysis": 1}


@dataclass
class StudyRun:
    """The artifacts of one run, in stage order, with the config that produced them."""

    study: StudyConfig
    artifacts: dict[str, Artifact] = field(default_factory=dict)

    @property
    def gains_stage(self) -> str:
        return "cmaes" if "cmaes" in self.artifacts else "lqr"

    @property
    def is_gait_study(self) -> bool:
        return "gait_design" in self.artifacts

    @property
    def is_walker_study(self) -> bool:
        return "gait_trace" in self.artifacts


class _Context:
    """Builds the robot's step map only if some stage has to be computed."""

    def __init__(self, study: StudyConfig):
        self.study = study
        self._step_map = None
        self.build_seconds = 0.0  # generating, compiling or loading the engine (not a stage's work)
        self._eval_step_map = None
        self.param_overrides: dict[str, Any] = {}  # robot parameters an upstream stage set (walker3d: the roll law's rest state)

    def robot_params(self) -> dict[str, Any]:
        """The robot's parameters as the stages use them: the config's, with the upstream stages' settings."""
        return {**dict(self.study.robot.params), **self.param_overrides}

    def set_params(self, **values) -> None:
        """Set robot parameters that come out of a stage (they enter the kernels' constants, not the code)."""
        self.param_overrides.update(values)
        for sm in {id(m): m for m in (self._step_map, self._eval_step_map) if m is not None}.values():
            for k, v in values.items():
                setattr(sm.robot.params, k, v)

    def eval_engine_settings(self) -> dict[str, Any]:
        """The engine settings of the disturbance bouts: engine.settings with evaluation.engine_settings over them."""
        s = self.study
        return {**dict(s.engine.settings), **dict(s.evaluation.engine_settings.get(s.engine.name, {}))}

    @property
    def eval_step_map(self):
        """The step map of the disturbance bouts (the study's own unless evaluation.engine_settings changes it)."""
        if not self.study.evaluation.engine_settings.get(self.study.engine.name):
            return self.step_map
        if self._eval_step_map is None:
            s = self.study
            t0 = time.perf_counter()
            self._eval_step_map = make_step_map(make_robot(s.robot.name, self.robot_params()), s.engine.name,
                                                **self.eval_engine_settings())
            self.build_seconds += time.perf_counter() - t0
        return self._eval_step_map

    @property
    def step_map(self):
        if self._step_map is None:
            s = self.study
            t0 = time.perf_counter()
            self._step_map = make_step_map(make_robot(s.robot.name, self.robot_params()), s.engine.name, **s.engine.settings)
            built = time.perf_counter() - t0
            self.build_seconds += built  # += : the bouts' step map may have been built first, in the same stage
            log.info("built %s on the %s engine in %.1f s", s.robot.name, s.engine.name, built)
        return self._step_map


def _input_index(study: StudyConfig) -> list[int]:
    names = study.robot_inputs
    return [names.index(n) for n in study.controller.inputs]


def _full_input(study: StudyConfig, u: np.ndarray) -> np.ndarray:
    full = np.zeros(len(study.robot_inputs))
    full[_input_index(study)] = u
    return full


def u_full(lc: Artifact) -> np.ndarray:
    """The robot's whole input vector on the limit cycle (the inputs not controlled stay there)."""
    return np.asarray(lc.summary["u_full"], float)


def u_star(study: StudyConfig, lc: Artifact) -> np.ndarray:
    """u* of the controlled inputs: the controller's nominal, or the limit cycle's (nominal: null)."""
    return u_full(lc)[_input_index(study)]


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
    fixed = [(v - 0.5 * (hi - lo), v + 0.5 * (hi - lo)) if i in bad else (lo, hi)
             for i, (v, (lo, hi)) in enumerate(zip(u, limits))]
    names = study.controller.inputs
    raise ConfigError("controller.limits: the gait's " + "; ".join(
        f"{names[i]} u* = {u[i]:.6g} lies outside [{limits[i][0]:g}, {limits[i][1]:g}]" for i in bad)
        + ", so the law could not hold the gait it is designed around. Limits of the same width about u* would be "
        "controller.limits=[" + ",".join(f"[{lo:.4g},{hi:.4g}]" for lo, hi in fixed) + "], or keep the limits as "
        "offsets from u* with controller.limits_about=nominal")


def _input_scale(study: StudyConfig) -> np.ndarray:
    c = study.controller
    return np.ones(len(c.inputs)) if c.input_scale is None else np.asarray(c.input_scale, float)


def _matrix_table(name: str, M: np.ndarray, rows, cols) -> pd.DataFrame:
    return pd.DataFrame([{"matrix": name, "row": r, "col": c, "value": float(M[i, j])}
                         for i, r in enumerate(rows) for j, c in enumerate(cols)])


def matrix(art: Artifact, name: str) -> np.ndarray:
    """A matrix stored in long form (matrix, row, col, value), rows and columns in stored order."""
    t = art.table[art.table["matrix"] == name]
    rows, cols = list(dict.fromkeys(t["row"])), list(dict.fromkeys(t["col"]))
    M = np.zeros((len(rows), len(cols)))
    for r, c, v in zip(t["row"], t["col"], t["value"]):
        M[rows.index(r), cols.index(c)] = v
    return M


def fixed_state(art: Artifact) -> np.ndarray:
    return art.table["x_star"].to_numpy(float)


# ---- stages ------------------------------------------------------------------------------------
def stage_limit_cycle(ctx: _Context) -> tuple[pd.DataFrame, dict]:
    s = ctx.study
    u_all = _full_input(s, np.array(s.controller.nominal))
    fp = fixed_point(ctx.step_map, ctx.step_map.robot.x_guess(), u_all, ctx.step_map.zero_disturbance(),
                     s.limit_cycle.tolerance, s.limit_cycle.max_iterations, s.limit_cycle.fd_step)
    table = pd.DataFrame({"state": list(s.state_names), "x_star": fp.x, "x_next": fp.x + 0.0})
    i = fp.info
    summary = {"residual": fp.residual, "iterations": fp.iterations, "residual_history": fp.history,
               "period_s": i.period, "speed_mps": i.speed, "step_length_m": i.step_length, "step_width_m": i.step_width,
               "positive_work_J": i.positive_work, "impact_loss_J": i.impact_loss,
               "u_star": list(s.controller.nominal), "inputs": list(s.controller.inputs), "u_full": u_all.tolist()}
    log.info("limit cycle: |P(x) - x| = %.2e after %d Newton iterations; period %.6f s, speed %.4f m/s",
             fp.residual, fp.iterations, i.period, i.speed)
    return table, summary


def is_split(study: StudyConfig) -> bool:
    """Each input decided at its own time (controller.section = split; pipeline/split.py)."""
    return study.controller.section == "split"


def _robot(study: StudyConfig):
    return ROBOTS[study.robot.name](study.robot_params)


def split_model(study: StudyConfig, lin: Artifact) -> split.SplitModel:
    """The period-2 linear model of a split law from the linearize stage's half-step matrices."""
    return split.model(_robot(study), _input_index(study), matrix(lin, "A1"), matrix(lin, "B1"), matrix(lin, "A2"),
                       matrix(lin, "B2"))


def closed_loop_eigenvalues(study: StudyConfig, lin: Artifact, K: np.ndarray) -> np.ndarray:
    """Floquet multipliers of the closed loop u = u* - K (x - x*) on the linear model, largest modulus first."""
    if is_split(study):
        return split.closed_loop_multipliers(split_model(study, lin), K)
    return floquet_multipliers(matrix(lin, "A"), matrix(lin, "B"), K)


def stage_linearize(ctx: _Context, lc: Artifact) -> tuple[pd.DataFrame, dict]:
    s = ctx.study
    robot = ROBOTS[s.robot.name]
    x_star = fixed_state(lc)
    index, inputs, dists = _input_index(s), list(s.controller.inputs), list(robot.disturbance_names)
    halves = None
    if is_split(s):  # each half step, then the whole step composed from them
        r = ctx.step_map.robot
        a, b = halves = split.half_linearizations(ctx.step_map, x_star, u_full(lc), index, s.linearize.fd_step,
                                                  _input_scale(s))
        lin = Linearization(*split.lifted(r, index, a.A, a.B, a.W, b.A, b.B, b.W), max(a.halving_change, b.halving_change))
    else:
        lin = linearize(ctx.step_map, x_star, u_full(lc), index, s.linearize.fd_step, _input_scale(s))
    if lin.halving_change > s.linearize.halving_tolerance:
        raise RuntimeError(f"linearization is not converged in its step: halving linearize.fd_step={s.linearize.fd_step:g} "
                           f"changed [A B W] by {lin.halving_change:.2e} (relative) > linearize.halving_tolerance="
                           f"{s.linearize.halving_tolerance:g}; tighten the engine's accuracy or change the step")
    states = list(s.state_names)
    tables = [_matrix_table("A", lin.A, states, states), _matrix_table("B", lin.B, states, inputs),
              _matrix_table("W", lin.W, states, dists)]
    if halves:
        mid, strike = list(r.midstance_state_names), [f"strike_{n}" for n in r.strike_state_names]
        tables += [_matrix_table("A1", a.A, strike, mid), _matrix_table("B1", a.B, strike, inputs),
                   _matrix_table("W1", a.W, strike, dists), _matrix_table("A2", b.A, mid, strike),
                   _matrix_table("B2", b.B, mid, inputs), _matrix_table("W2", b.W, mid, dists)]
    table = pd.concat(tables, ignore_index=True)
    eig = floquet_multipliers(lin.A, lin.B, np.zeros((lin.B.shape[1], lin.A.shape[0])))
    summary = {"fd_step": s.linearize.fd_step, "halving_change": lin.halving_change,
               "open_loop_multipliers_abs": np.abs(eig).tolist(), "open_loop_max_multiplier": float(np.abs(eig[0]))}
    log.info("linearized: open-loop largest Floquet multiplier %.4f (halving change %.1e)", abs(eig[0]), lin.halving_change)
    return table, summary


def stage_lqr(ctx: _Context, lin: Artifact) -> tuple[pd.DataFrame, dict]:
    s = ctx.study
    A, B = matrix(lin, "A"), matrix(lin, "B")
    R = np.asarray(s.design.lqr.R, float) / _input_scale(s) ** 2  # R per input, in units of its typical size
    if is_split(s):  # the period-2 system's periodic Riccati equation
        K = split.periodic_lqr(split_model(s, lin), s.design.lqr.Q, R)
    else:
        K = lqr_gain(A, B, np.diag(s.design.lqr.Q), np.diag(R))
    eig = closed_loop_eigenvalues(s, lin, K)
    table = _matrix_table("K", K, list(s.controller.inputs), list(s.state_names))
    summary = {"Q": s.design.lqr.Q, "R": s.design.lqr.R, "R_scaled": R.tolist(), "closed_loop_multipliers_abs": np.abs(eig).tolist(),
               "closed_loop_max_multiplier": float(np.abs(eig[0]))}
    log.info("LQR: closed-loop largest Floquet multiplier %.4f", abs(eig[0]))
    return table, summary


def _evaluation_spec(ctx: _Context, lc: Artifact) -> EvaluationSpec:
    s = ctx.study
    return EvaluationSpec(
        robot=s.robot.name, robot_params=ctx.robot_params(), engine=s.engine.name,
        engine_settings=ctx.eval_engine_settings(), disturbance=s.disturbance.name,
        evaluation=asdict(s.evaluation), x_star=tuple(fixed_state(lc)), u_star=tuple(u_star(s, lc)),
        input_index=tuple(_input_index(s)), limits=tuple(law_limits(s, lc)), u_base=tuple(u_full(lc)))


def policy(study: StudyConfig, lc: Artifact, K: np.ndarray) -> Policy:
    """The once-per-step law u = clip(u* - K (x - x*)) of this study around its limit cycle."""
    return Policy(fixed_state(lc), u_star(study, lc), K, tuple(law_limits(study, lc)), np.array(_input_index(study)),
                  u_full(lc))


LINEAR_RANGE_TOLERANCE = 0.1  # the study's: B within 10 % of the small-perturbation B


def stage_linear_analysis(ctx: _Context, lc: Artifact, lin: Artifact) -> tuple[pd.DataFrame, dict]:
    """The study's analyses on the linear model at the section (spec walker3d.md section 6), for this
    family's inputs: how each input's effect on the centre-of-mass states aligns with each disturbance's
    (angles weighted against rates by the robot's ``com_angle_weight``, vectors normalised); the condition
    number of the centre-of-mass controllability matrix [B, A B, A^2 B] on those states; each input's
    linear range (the largest perturbation whose central-difference B column stays within 10 % of the
    small-perturbation one, on a grid of doublings from a hundredth of the input's scale)."""
    s = ctx.study
    robot = ROBOTS[s.robot.name]
    states = list(s.state_names)
    rows_s = [states.index(n) for n in robot.com_states]
    weight = np.array([robot.com_angle_weight if not n.endswith("_rate") else 1.0 for n in robot.com_states])
    A, B, W = matrix(lin, "A"), matrix(lin, "B"), matrix(lin, "W")
    inputs, dists = list(s.controller.inputs), list(robot.disturbance_names)

    def unit(v):
        v = weight * v[rows_s]
        n = np.linalg.norm(v)
        return v / n if n > 0 else v

    table_rows = []
    for j, name in enumerate(inputs):
        for k, d in enumerate(dists):
            table_rows.append({"kind": "alignment", "input": name, "with": d, "value": float(abs(unit(B[:, j]) @ unit(W[:, k])))})
    C = np.hstack([B, A @ B, A @ A @ B])[rows_s] * weight[:, None]
    sv = np.linalg.svd(C, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    # linear range of each input
    sm, x_star, u0 = ctx.step_map, fixed_state(lc), u_full(lc)
    index, scale = _input_index(s), _input_scale(s)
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
    summary = {"alignment": {f"{r['input']}|{r['with']}": r["value"] for r in table_rows if r["kind"] == "alignment"},
               "controllability_condition": cond, "linear_range": ranges, "com_states": list(robot.com_states),
               "angle_weight": robot.com_angle_weight}
    log.info("linear analysis: centre-of-mass controllability condition %.3g; linear range %s", cond,
             ", ".join(f"{k} {v:.3g}" for k, v in ranges.items()))
    return pd.DataFrame(table_rows), summary


def sensor_mask(study: StudyConfig) -> np.ndarray | None:
    """K's entries the law may use: a reduced-order law's sensors' columns, a split law's own section's (each input
    on the state where it is decided), or None for full-state feedback."""
    c = study.controller
    structure = split.mask(_robot(study), _input_index(study)) if is_split(study) else None
    if c.sensors is None:
        return structure
    states = list(study.state_names)
    mask = np.zeros((len(c.inputs), len(states)), bool)
    mask[:, [states.index(n) for n in c.sensors]] = True
    return mask if structure is None else mask & structure


def stage_regression(ctx: _Context, lc: Artifact, lqr: Artifact) -> tuple[pd.DataFrame, dict]:
    """The reduced-order law's first design: run the full-state LQR law of the same inputs on disturbed bouts,
    and fit its commands u* - K (x - x*) by least squares on the sensors' deviations alone."""
    s, r = ctx.study, ctx.study.design.regression
    sm = ctx.eval_step_map
    K_full = matrix(lqr, "K")
    law = policy(s, lc, K_full)
    states = list(s.state_names)
    cols = [states.index(n) for n in s.controller.sensors]
    dist = DISTURBANCES[s.disturbance.name]
    lo, hi = np.array(law_limits(s, lc)).T
    X, U = [], []
    for pattern in range(r.patterns):
        W = disturbance_matrix(dist, sm.robot.disturbance_names, dist.unit_pattern(r.seed, pattern, r.n_steps), r.magnitude)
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
    rms_error = float(np.sqrt(np.mean(resid ** 2)) / max(np.sqrt(np.mean(U ** 2)), 1e-300))
    table = _matrix_table("K", K, list(s.controller.inputs), states)
    summary = {"samples": len(X), "rms_error_relative": rms_error, "sensors": list(s.controller.sensors),
               "K_full": K_full.tolist(), "magnitude": r.magnitude, "patterns": r.patterns}
    log.info("regression of the full-state law on %s: %d samples, RMS error %.1f %% of the command",
             ", ".join(s.controller.sensors), len(X), 100 * rms_error)
    return table, summary


def stage_cmaes(ctx: _Context, store: ArtifactStore, key: str, lc: Artifact, lqr: Artifact,
                lin: Artifact) -> tuple[pd.DataFrame, dict]:
    """``lin``: the linearization the LQR gain came from (in the stage's key through lqr's), for stable_only."""
    s = ctx.study
    K0 = matrix(lqr, "K")

    def stable(K_flat):  # the designed gait linearly stable under u = u* - K (x - x*)
        return float(np.max(np.abs(closed_loop_eigenvalues(s, lin, np.reshape(K_flat, K0.shape))))) < 1.0

    result = run_cmaes(_evaluation_spec(ctx, lc), K0, s.design.cmaes, store.path("cmaes", key, ".ckpt.pkl"), s.executor, log.info,
                       sensor_mask(s), admissible=stable if s.design.cmaes.stable_only else None)
    table = pd.DataFrame(result["history"])
    best = result["best"]
    K = np.asarray(best["K"]).reshape(K0.shape)
    summary = {"K": K.tolist(), "inputs": list(s.controller.inputs), "states": list(s.state_names),
               "h_best": best["h"], "f_best": best["f"], "best_generation": best["generation"],
               "generations": int(table["generation"].max()), "stop": result["stop"]}
    return table, summary


def _gain(art: Artifact) -> np.ndarray:
    return matrix(art, "K") if art.stage in ("lqr", "regression") else np.asarray(art.summary["K"])


def _held_out(ctx: _Context, lc: Artifact, K: np.ndarray) -> dict:
    """h of gain K on the evaluation's held-out patterns: mean, spread, per pattern, and how each first failure ended."""
    s = ctx.study
    dist = DISTURBANCES[s.disturbance.name]
    results = tolerance(ctx.eval_step_map, policy(s, lc, K), dist, s.evaluation, held_out_patterns(dist, s.evaluation))
    h = [r.magnitude for r in results]

    def ended(r):
        failed = [b for m, b in r.trials if not b.survived and m == r.first_failure]
        return how_it_ended(failed[0].reason, failed[0].outcome.value, failed[0].steps) if failed else "-"

    return {"patterns": [r.pattern for r in results], "h_mean": float(np.mean(h)), "h_std": float(np.std(h)),
            "h_per_pattern": h, "fall_beyond": [ended(r) for r in results], "capped": [bool(r.capped) for r in results]}


def _warn_capped(s, summary: dict) -> None:
    """A warning where a tolerance search met no fall up to ``evaluation.max_magnitude``: its figure is the largest
    magnitude tried, a lower bound, not a tolerance (a disturbance that barely acts on the model does this: a
    lateral impulse at the strike on the hinge-toe walker, whose double support takes it)."""
    capped = capped_counts(summary)
    if capped:
        log.warning("evaluate: no fall at any magnitude tried up to evaluation.max_magnitude = %g %s on %s: those "
                    "figures (the largest magnitude tried, at or below it) are lower bounds, not tolerances; raise "
                    "evaluation.max_magnitude, or check that the "
                    "%s acts on this model", s.evaluation.max_magnitude, summary["unit"], capped_text(capped),
                    s.disturbance.name)


def stage_evaluate(ctx: _Context, lc: Artifact, lin: Artifact, gains: Artifact,
                   seed: Artifact | None = None) -> tuple[pd.DataFrame, dict]:
    """The tolerance of the design's gains on the evaluation's patterns, bout by bout; with
    ``evaluation.holdout_patterns``, also on patterns no design saw, for these gains and for the gains CMA-ES
    started from (``seed``: the LQR or regression artifact)."""
    s = ctx.study
    K = _gain(gains)
    law = policy(s, lc, K)
    results = tolerance(ctx.eval_step_map, law, DISTURBANCES[s.disturbance.name], s.evaluation)
    sensitivity = gait_sensitivity(ctx.step_map, law)
    rows = []
    for r in results:
        for m, bout in r.trials:
            rows.append({"pattern": r.pattern, "magnitude": m, "steps": bout.steps, "survived": bout.survived,
                         "outcome": bout.outcome.value, "reason": bout.reason, "speed_mps": bout.speed,
                         **{f"work_{j}_J": w for j, w in bout.positive_work.items()}})
    table = pd.DataFrame(rows)
    h = [r.magnitude for r in results]
    # Work per step at the largest survived magnitude of each pattern.
    at_h = [next(b for m, b in reversed(r.trials) if b.survived and m == r.magnitude) for r in results if r.trials[0][1].survived]
    work = {j: float(np.mean([b.positive_work.get(j, np.nan) for b in at_h])) for j in ROBOTS[s.robot.name].joint_names} if at_h else {}
    eig = closed_loop_eigenvalues(s, lin, K)
    summary = {"h_mean": float(np.mean(h)), "h_std": float(np.std(h)), "h_per_pattern": h,
               "first_failure": [r.first_failure for r in results], "capped": [r.capped for r in results],
               "unit": DISTURBANCES[s.disturbance.name].unit, "gains_from": gains.stage, "K": K.tolist(),
               "closed_loop_max_multiplier": float(np.abs(eig[0])), "positive_work_at_h_J": work,
               "gait_sensitivity_norm": sensitivity["norm"] if sensitivity else float("nan"),
               "gait_sensitivity": sensitivity,  # the norm's parts: each step's period change, the disturbed step's term
               # undisturbed from x* over the bout length on the bouts' engine: does the loop keep the designed gait?
               "undisturbed": undisturbed_departure(ctx.eval_step_map, law, s.evaluation.n_steps),
               "bouts": len(rows), "n_steps": s.evaluation.n_steps}
    if held_out_patterns(DISTURBANCES[s.disturbance.name], s.evaluation):
        summary["held_out"] = _held_out(ctx, lc, K)
        if seed is not None:
            summary["held_out_seed"] = {"gains_from": seed.stage, **_held_out(ctx, lc, _gain(seed))}
        log.info("evaluate: on %d held-out patterns, %s gains %.4g +- %.2g %s%s", len(summary["held_out"]["patterns"]),
                 gains.stage, summary["held_out"]["h_mean"], summary["held_out"]["h_std"], summary["unit"],
                 "" if seed is None else f"; {seed.stage} gains {summary['held_out_seed']['h_mean']:.4g} "
                 f"+- {summary['held_out_seed']['h_std']:.2g}")
    log.info("evaluate (%s gains): maximum tolerable %s %.4g %s over %d pattern(s), %d bouts",
             gains.stage, s.disturbance.name, np.mean(h), summary["unit"], len(h), len(rows))
    _warn_capped(s, summary)
    if summary["undisturbed"]["left_gait"]:
        log.warning("evaluate: undisturbed from x*, the closed loop %s: its tolerance is not the designed gait's",
                    departure_text(summary["undisturbed"]))
    return table, summary


def stage_energy(ctx: _Context, lc: Artifact, gains: Artifact, ev: Artifact) -> tuple[pd.DataFrame, dict]:
    """Positive work per step by joint, speed and the share of steps without heel rise at magnitudes from
    0 to the tolerance h (the study's Fig. 7) and at ``evaluation.energy_magnitudes``, on the evaluation's
    patterns; one bout per level and pattern (levels in order of magnitude). Work per step is over the steps
    a bout walked: beyond h a bout may fall (``survived``)."""
    s = ctx.study
    sm = ctx.eval_step_map
    K = _gain(gains)
    law = policy(s, lc, K)
    dist = DISTURBANCES[s.disturbance.name]
    h = ev.summary["h_mean"]
    channels = sm.robot.disturbance_names
    rows = []
    magnitudes = sorted({float(m) for m in np.linspace(0.0, h, s.evaluation.energy_levels)}
                        | {float(m) for m in s.evaluation.energy_magnitudes})
    for level, m in enumerate(magnitudes):
        for pattern in range(s.evaluation.patterns):
            W = disturbance_matrix(dist, channels, dist.unit_pattern(s.evaluation.seed, pattern, s.evaluation.n_steps), m)
            row = {"level": level, "magnitude": float(m), "pattern": pattern}
            if getattr(sm.robot, "modal", False):  # the modal engine's per-step records: heel rise as well
                steps, status, reason, rec = sm.bout_records(law.x_star, law.x_star, law.u_star, law.K, law.limits,
                                                             law.input_index, W, law.u_base)
                n = sm.module.N_REC_FIXED
                row.update(steps=steps, survived=steps == len(W), speed_mps=float(rec[:, 3].mean()) if steps else np.nan,
                           no_heel_rise=float(1.0 - rec[:, 8].mean()) if steps else np.nan)
                for a, j in enumerate(sm.robot.joint_names):
                    row[f"work_{j}_J"] = float(rec[:, n + a].mean()) if steps else np.nan
            else:
                b = run_bout(sm, law, W)
                row.update(steps=b.steps, survived=b.survived, speed_mps=b.speed, no_heel_rise=np.nan,
                           **{f"work_{j}_J": w for j, w in b.positive_work.items()})
            rows.append(row)
    table = pd.DataFrame(rows)
    work_cols = [c for c in table.columns if c.startswith("work_")]
    table["work_total_J"] = table[work_cols].sum(axis=1, min_count=1)  # a bout that walked no step has no work: NaN
    by_level = table.groupby("level").mean(numeric_only=True)
    summary = {"levels": len(magnitudes), "h": h, "unit": dist.unit,
               "total_work_J": by_level["work_total_J"].tolist(), "speed_mps": by_level["speed_mps"].tolist(),
               "survived": table.groupby("level")["survived"].mean().tolist(),
               "no_heel_rise": by_level["no_heel_rise"].tolist(), "magnitudes": by_level["magnitude"].tolist()}
    log.info("energy: positive work per step %.1f J at %.4g %s, %.1f J at %.4g %s (h = %.4g); speed %.3f -> %.3f m/s",
             summary["total_work_J"][0], magnitudes[0], dist.unit, summary["total_work_J"][-1], magnitudes[-1],
             dist.unit, h, summary["speed_mps"][0], summary["speed_mps"][-1])
    return table, summary


def stage_convergence(ctx: _Context, lc: Artifact, gains: Artifact) -> tuple[pd.DataFrame, dict]:
    """The study's convergence test of the bout length: the maximum tolerable disturbance with bouts of
    each length in ``evaluation.convergence_steps`` on ``convergence_patterns`` random patterns (the gains
    evaluated), its mean and spread per length (the study's Fig. 5)."""
    from types import SimpleNamespace

    s = ctx.study
    K = _gain(gains)
    law = policy(s, lc, K)
    rows = []
    for n in s.evaluation.convergence_steps:
        cfg = SimpleNamespace(**{**asdict(s.evaluation), "n_steps": int(n), "patterns": s.evaluation.convergence_patterns})
        for r in tolerance(ctx.eval_step_map, law, DISTURBANCES[s.disturbance.name], cfg):
            rows.append({"n_steps": int(n), "pattern": r.pattern, "h": r.magnitude, "bouts": len(r.trials)})
    table = pd.DataFrame(rows)
    g = table.groupby("n_steps")["h"]
    mean, std = g.mean(), g.std(ddof=0)
    last = float(mean.iloc[-1])
    summary = {"n_steps": [int(n) for n in mean.index], "h_mean": mean.tolist(), "h_std": std.tolist(),
               "relative_to_longest": (mean / last).tolist() if last > 0 else None,
               "spread_relative": (std / mean).tolist(), "unit": DISTURBANCES[s.disturbance.name].unit}
    log.info("convergence: h %s over bout lengths %s", ", ".join(f"{v:.4g}" for v in mean), summary["n_steps"])
    return table, summary


# ---- orchestration -------------------------------------------------------------------------------
def _cmaes_key_config(s: StudyConfig) -> dict | None:
    """design.cmaes as the cmaes stage's key hashes it: a field added after artifacts were stored (scale_floor,
    patterns, stable_only, cost) enters only when set off its default, so those artifacts keep their keys.
    tie_order enters when it is stable (its default): every artifact stored before it was ranked the numpy way."""
    if not s.design.cmaes:
        return None
    c = asdict(s.design.cmaes)
    if c.get("scale_floor") == "mean":
        del c["scale_floor"]
    if c.get("patterns") == "fixed":
        del c["patterns"]
    if not c.get("stable_only"):
        c.pop("stable_only", None)
    if c.get("cost") == "h":
        del c["cost"]
    if c.get("tie_order") == "numpy":
        del c["tie_order"]
    return c


def stage_configs(s: StudyConfig) -> dict[str, dict[str, Any]]:
    """Exactly the config each stage's key hashes (upstream stages enter through their keys)."""
    model = {"robot": {"name": s.robot.name, "params": asdict(s.robot_params)},
             "engine": {"name": s.engine.name, "settings": asdict(s.engine_settings)},
             "controller": {"inputs": s.controller.inputs, "nominal": s.controller.nominal}}
    # limits about u* enter the keys only when asked for (the artifacts stored before the field keep theirs); u* itself
    # enters through the limit cycle's key upstream
    limits_about = {"limits_about": "nominal"} if s.controller.limits_about == "nominal" else {}
    # the search's first magnitude enters as the one this disturbance's search starts at, so a study whose
    # initial_magnitude_by_disturbance does not name its disturbance keeps the key it had before the field
    evaluation = {"evaluation": {**{k: v for k, v in asdict(s.evaluation).items()
                                    if k not in ("name", "energy_levels", "energy_magnitudes", "convergence_steps",
                                                 "convergence_patterns", "holdout_patterns",
                                                 "initial_magnitude_by_disturbance")},
                                 "initial_magnitude": initial_magnitude(s.evaluation, DISTURBANCES[s.disturbance.name])},
                  "disturbance": s.disturbance.name, "limits": s.input_limits, **limits_about}
    # the held-out patterns enter the evaluate stage's key only (no design sees them), and only when asked
    # for, so the artifacts stored before the field existed keep their keys
    evaluate = evaluation if not s.evaluation.holdout_patterns else {**evaluation, "holdout_patterns": s.evaluation.holdout_patterns}
    return {
        "limit_cycle": {**model, "limit_cycle": asdict(s.limit_cycle)},
        "linearize": {"linearize": asdict(s.linearize), "inputs": s.controller.inputs, "input_scale": s.controller.input_scale},
        "lqr": {"lqr": asdict(s.design.lqr)},
        "regression": {"regression": asdict(s.design.regression) if s.design.regression else None,
                       "sensors": s.controller.sensors, "disturbance": s.disturbance.name, "limits": s.input_limits,
                       **limits_about,
                       "engine_settings": s.evaluation.engine_settings},
        "cmaes": {"cmaes": _cmaes_key_config(s), **evaluation},
        "evaluate": evaluate,
        # magnitudes beyond the levels enter the key only when asked for (the earlier artifacts keep theirs)
        "energy": {"energy_levels": s.evaluation.energy_levels,
                   **({"energy_magnitudes": s.evaluation.energy_magnitudes} if s.evaluation.energy_magnitudes else {})},
        "linear_analysis": {"linear_range_tolerance": LINEAR_RANGE_TOLERANCE},  # inputs and scales: in linearize's key
        "convergence": {"convergence_steps": s.evaluation.convergence_steps, "convergence_patterns": s.evaluation.convergence_patterns},
    }


def stage_runner(store: ArtifactStore, ctx: _Context, run: StudyRun, configs: dict, versions: dict):
    """``stage(name, upstream, compute)``: the artifact of one stage, read from the store or computed.

    ``compute(key) -> (table, summary)``; its wall time (without building the engine) goes
    into the summary; the artifact lands in ``run.artifacts``. Shared by every stage chain.
    """

    def stage(name: str, upstream: dict[str, Artifact], compute) -> Artifact:
        up_keys = {k: a.key for k, a in upstream.items()}
        key = stage_key(name, configs[name], up_keys, versions[name])
        t0 = time.perf_counter()

        def timed():
            build_before = ctx.build_seconds
            table, summary = compute(key)
            summary["wall_time_s"] = time.perf_counter() - t0 - (ctx.build_seconds - build_before)
            return table, summary

        art = store.get_or_compute(name, key, configs[name], up_keys, timed)
        if art.cached:
            log.info("%s: cached artifact %s (not recomputed)", name, key)
        else:
            log.info("%s: computed artifact %s in %.1f s", name, key, art.summary["wall_time_s"])
        run.artifacts[name] = art
        return art

    return stage


def run_study(study: StudyConfig, store: ArtifactStore) -> StudyRun:
    """Run (or read from the store) every stage the design method needs."""
    ctx = _Context(study)
    run = StudyRun(study)
    design = DESIGNS[study.design.name]
    if design.gait:  # a gait study: gait design -> limit cycle -> terrain evaluation -> efficiency
        from .gait_stages import run_gait_study

        run_gait_study(study, store, run, ctx)
        return run
    if study.limit_cycle_only:  # a robot without a controller family yet (walker3d): its gait, then stop
        from .walker_stages import WALKER_STAGE_VERSIONS, run_walker_study, walker_stage_configs

        run_walker_study(study, store, run, ctx, stage_runner(store, ctx, run, walker_stage_configs(study), WALKER_STAGE_VERSIONS))
        log.info("%s has no once-per-step controller family yet: the run stops after the limit cycle", study.robot.name)
        return run
    if getattr(ROBOTS[study.robot.name], "modal", False):  # walker3d: its gait search, then the controller's stages
        from .walker_stages import WALKER_STAGE_VERSIONS, apply_cycle_params, run_walker_study, walker_stage_configs

        stage = stage_runner(store, ctx, run, {**stage_configs(study), **walker_stage_configs(study)},
                             {**STAGE_VERSIONS, **WALKER_STAGE_VERSIONS})
        lc, trace = run_walker_study(study, store, run, ctx, stage)
        apply_cycle_params(ctx, trace)
    else:
        stage = stage_runner(store, ctx, run, stage_configs(study), STAGE_VERSIONS)
        lc = stage("limit_cycle", {}, lambda k: stage_limit_cycle(ctx))
    check_nominal_within_limits(study, lc)
    lin = stage("linearize", {"limit_cycle": lc}, lambda k: stage_linearize(ctx, lc))
    if getattr(ROBOTS[study.robot.name], "com_states", None):
        stage("linear_analysis", {"linearize": lin}, lambda k: stage_linear_analysis(ctx, lc, lin))
    gains = stage("lqr", {"linearize": lin}, lambda k: stage_lqr(ctx, lin))
    if "regression" in design.stages:
        full = gains
        gains = stage("regression", {"lqr": full, "limit_cycle": lc}, lambda k: stage_regression(ctx, lc, full))
    seed = None
    if "cmaes" in design.stages:
        seed = lqr = gains
        gains = stage("cmaes", {"lqr": lqr, "limit_cycle": lc}, lambda k: stage_cmaes(ctx, store, k, lc, lqr, lin))
    ev = stage("evaluate", {"gains": gains, "linearize": lin}, lambda k: stage_evaluate(ctx, lc, lin, gains, seed))
    if study.evaluation.energy_levels > 0 or study.evaluation.energy_magnitudes:
        stage("energy", {"evaluate": ev}, lambda k: stage_energy(ctx, lc, gains, ev))
    if study.evaluation.convergence_steps:
        stage("convergence", {"evaluate": ev}, lambda k: stage_convergence(ctx, lc, gains))
    return run
