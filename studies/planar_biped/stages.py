"""The stages of the planar biped's gait study (gait design -> limit cycle -> terrain evaluation -> efficiency).

Run by the virtual-constraint designs (``design=hzd_nominal|hzd_robust_scaled|hzd_robust_unscaled|hzd_given``,
registered with their own chain, ``DesignMethod.run``) instead of the feedback-gain chain:
the design is the gait itself (its inputs u: the Bezier coefficients beta and the phase
range, held from step to step), so
there is no step-to-step feedback to linearize or tune; the low-level law (robot.params.law,
the study's PD law by default) keeps the outputs on the virtual constraints within a step.

- ``gait_design``: SNOPT (or IPOPT) over [u, pre-impact phase rate] (``gait_design``) on
  the design law.
- ``limit_cycle``: the designed gait's fixed point under the evaluation law (Newton from
  the design's x0), its Floquet multipliers, speed and work.
- ``terrain_evaluation``: each terrain type's seeded terrains (``terrain``) walked
  from the fixed point until ``max_steps`` or a fall, the fall's reason, the statistics of
  the spec's table; trials run in parallel worker processes (``executor.workers``).
- ``efficiency``: J0 (positive joint work per distance) on the periodic orbit under a
  constant step change every step (found from the state 30 steps onto the staircase reach, or
  by continuation from the flat orbit), stable or not by its Floquet multipliers, or "unstable"
  where none is found.
"""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.executors import LocalExecutor, worker_step_map
from pipeline.limit_cycle import LimitCycleError, fixed_point, jacobian
from pipeline.orchestration import StageDef, model_config
from pipeline.schema import StudyConfig
from pipeline.store import Artifact
from plants import Outcome

from .gait_design import GaitProblem, solve_gait, unmet_text
from .terrain import seeded_terrains, steps_to_fall_statistics, terrain_from_csv

log = logging.getLogger("pipeline")

_CODE = ("studies.planar_biped.stages", "pipeline.limit_cycle")
GAIT_STAGES = {
    "gait_design": StageDef("gait_design", 4, (*_CODE, "studies.planar_biped.gait_design"), model=True),
    "limit_cycle": StageDef("limit_cycle", 5, _CODE),
    "terrain_evaluation": StageDef("terrain_evaluation", 6, (*_CODE, "studies.planar_biped.terrain")),
    "efficiency": StageDef("efficiency", 6, _CODE),
}


@dataclass(frozen=True)
class TrialSpec:
    """What a worker needs to walk a gait over terrains: picklable; the step map is built once per process."""

    robot: str
    robot_params: dict
    engine: str
    engine_settings: dict
    x_star: tuple[float, ...]
    u: tuple[float, ...]  # the gait's inputs
    step_length: float
    terrain: dict


def run_trial(spec: TrialSpec, task: tuple[str, int]) -> dict:
    """Walk terrain ``task = (kind, index)`` from the fixed point: steps, outcome, reason, and per step the
    minimum angular momentum about the stance foot (kg m^2/s) and the energy lost at its impact (J)."""
    kind, index = task
    sm = worker_step_map(spec)
    t = spec.terrain
    x = np.array(spec.x_star)
    u = np.array(spec.u)
    K = np.zeros((len(u), len(x)))
    idx = np.arange(len(u))
    lim = (-1e9, 1e9)
    t0 = time.perf_counter()
    if kind == "step":
        changes = seeded_terrains("step", index + 1, t["seed"], n_steps=t["max_steps"], max_change=t["max_change"])[
            index
        ]
        steps, outcome, reason, records = sm.bout_records(x, x, u, K, lim, idx, changes[:, None])
        extra = {"mean_speed_mps": float(np.mean(records[:, 3])) if steps else np.nan}
    else:
        if kind == "sloped":
            length = 1.5 * t["max_steps"] * spec.step_length + 10.0
            terrain = seeded_terrains(
                "sloped",
                index + 1,
                t["seed"],
                length=length,
                max_change=t["max_change"],
                min_interval=t["min_interval"],
                max_interval=t["max_interval"],
            )[index]
        else:  # replay
            terrain = terrain_from_csv(t["replay_csv"])
        steps, outcome, reason, records, feet = sm.bout_terrain(
            x, x, u, K, lim, idx, terrain, t["max_steps"], length_guess=spec.step_length
        )
        extra = {
            "mean_speed_mps": float(np.mean(records[:, 3])) if steps else np.nan,
            "distance_m": float(feet[-1, 0] + records[-1, 1]) if steps else 0.0,
        }
        if kind == "replay":  # per step, for the report's plot of the course
            extra["per_step"] = {
                "file": t["replay_csv"],
                "speed": records[:, 3].tolist(),
                "foot_x": feet[:, 0].tolist(),
                "foot_z": feet[:, 1].tolist(),
                "terrain_x": [0.0, *terrain.edges.tolist()],
                "terrain_z": [0.0, *terrain.heights.tolist()],
            }
    return {
        "kind": kind,
        "terrain": index,
        "steps": int(steps),
        "finished": bool(steps >= t["max_steps"]),
        "outcome": outcome.value,
        "reason": reason,
        "seconds": time.perf_counter() - t0,
        "per_step_min_angular_momentum": records[:, 5].tolist(),
        "per_step_impact_loss_J": records[:, 4].tolist(),
        **extra,
    }


def _file_digest(path: str | None) -> str | None:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16] if path else None


# robot parameters the gait design does not read: the evaluation law and the ground's friction
EVALUATION_ONLY_PARAMS = ("law", "ground_friction")


def _designs_robust(g) -> bool:
    """Whether design.gait ``g`` optimizes a robust gait (the options only a robust design reads apply)."""
    return g.robust != "none" and g.optimize


def starts_from_nominal(g) -> bool:
    """Whether the design of ``g`` (design.gait) starts from the Nominal gait's design (design.gait.start)."""
    return _designs_robust(g) and g.start == "nominal"


def _nominal_study(s: StudyConfig) -> StudyConfig:
    """``s`` with design.gait.robust = none under the nominal design's name: the Nominal gait a robust design starts
    from, keyed as a sweep's hzd_nominal job keys its own."""
    from dataclasses import replace

    return replace(s, design=replace(s.design, name="hzd_nominal", gait=replace(s.design.gait, robust="none")))


def nominal_gait_configs(s: StudyConfig) -> dict:
    """The stage configs of the Nominal gait a robust design of ``s`` starts from."""
    return stage_configs(_nominal_study(s))


def stage_configs(s: StudyConfig) -> dict:
    t = asdict(s.evaluation.terrain)
    eff = {k: t.pop(k) for k in ("efficiency_changes", "efficiency_increment", "efficiency_tolerance")}
    t["replay_digest"] = _file_digest(t["replay_csv"])
    # The design runs on its own law (input-output linearization) whatever robot.params.law says, and
    # never checks slip or lift-off (its friction and normal-force constraints are smooth): those
    # parameters enter from the limit cycle on, so one gait serves every evaluation law and friction.
    params = asdict(s.robot_params)
    evaluation_only = {k: params.pop(k) for k in EVALUATION_ONLY_PARAMS if k in params}
    model = model_config(s)
    model["robot"]["params"] = params
    design_model = {**model, "controller": {"inputs": s.controller.inputs, "nominal": s.controller.nominal}}
    gait = asdict(s.design.gait)
    if not starts_from_nominal(s.design.gait):  # where the design starts is read only by a robust one from Nominal
        del gait["start"]
    return {
        "gait_design": {**design_model, "design": {"name": s.design.name, "gait": gait}},
        "limit_cycle": {"limit_cycle": asdict(s.limit_cycle), **evaluation_only},
        "terrain_evaluation": {"terrain": t},
        "efficiency": {**eff, "limit_cycle": asdict(s.limit_cycle)},
    }


def stage_gait_design(step_map, s: StudyConfig, start: Artifact | None = None) -> tuple[pd.DataFrame, dict]:
    """The gait design of ``s``, from controller.nominal and the robot's x_guess, or from the gait designed in ``start``
    (a gait_design artifact: design.gait.start = nominal)."""
    g = s.design.gait
    # the gradient's simulations on executor.workers threads (the design does not depend on how many)
    problem = GaitProblem(step_map, g, robust=g.robust, threads=s.executor.workers)
    if start is None:
        u0, x0, started = np.array(s.controller.nominal), step_map.robot.x_guess(), "controller.nominal"
    else:
        u0, x0 = np.array(start.summary["u"]), np.array(start.summary["x0"])
        started = f"the Nominal gait's design (gait_design/{start.key})"
    if g.start_perturbation:  # u = [beta, theta_min, theta_max]: the coefficients only
        u0 = np.r_[u0[:-2] * (1.0 + g.start_perturbation), u0[-2:]]
        started += f", its beta times 1 + {g.start_perturbation:g}"
    log.info("gait design (%s) starts from %s", g.robust, started)
    sol = solve_gait(problem, u0, x0, log.info)
    m = sol.metrics
    table = pd.DataFrame(sol.constraints)
    summary = {
        "robust": g.robust,
        "optimized": g.optimize,
        "u": sol.u.tolist(),
        "x0": sol.x0.tolist(),
        "inputs": list(s.controller.inputs),
        "theta_dot_pre_impact": sol.theta_dot,
        "periodicity_residual": sol.periodicity,
        "cost": sol.cost,
        "J0_J_per_m": sol.J0,
        "max_violation": sol.max_violation,
        "status": sol.status,
        "success": sol.success,
        "solver": sol.solver,
        "iterations": sol.iterations,
        "simulated_steps": sol.evaluations,
        "optimizer_seconds": sol.seconds,
        "gradient_threads": problem.threads,
        "history": sol.history,
        "design_law": "full (input-output linearization)",
        "period_s": m.period,
        "speed_mps": m.speed,
        "step_length_m": m.step_length,
        "peak_motor_torque_Nm": m.motor_torque.tolist(),
        "impact_loss_J": m.impact_loss,
        "started_from": started,
        # the starting point: the robot's x_guess and controller.nominal, or the Nominal design's x0 and u
        "x_guess": [float(v) for v in x0],
        "u_initial": [float(v) for v in u0],
    }
    return table, summary


def stage_limit_cycle(step_map, s: StudyConfig, gd: Artifact) -> tuple[pd.DataFrame, dict]:
    u, w = np.array(gd.summary["u"]), step_map.zero_disturbance()
    lc = s.limit_cycle
    try:
        fp = fixed_point(step_map, np.array(gd.summary["x0"]), u, w, lc.tolerance, lc.max_iterations, lc.fd_step)
    except LimitCycleError as err:
        raise LimitCycleError(
            f"the designed gait (design {gd.key}: {gd.summary['status']}, max. constraint violation "
            f"{gd.summary['max_violation']:.2g}) has no periodic orbit under the evaluation law "
            f"robot.params.law={s.robot_params.law}: {err}"
        ) from err
    A = jacobian(lambda z: step_map.step(z, u, w)[0], fp.x, lc.fd_step)
    eig = np.sort(np.abs(np.linalg.eigvals(A)))[::-1]
    i = fp.info
    table = pd.DataFrame({"state": list(step_map.robot.state_names), "x_star": fp.x, "x_design": gd.summary["x0"]})
    tr = step_map.trace(fp.x, u, w, dt=0.01)
    robot = step_map.robot
    nq = robot.nx // 2
    m = step_map.module
    if m.PIVOT_ROW >= 0:  # the angular momentum about the stance foot along the step (kg m^2/s)
        D = np.empty((m.NV, m.NV + 1))
        momentum = [float(m._pivot_momentum(np.ascontiguousarray(xk, float), D)) for xk in tr.x]
    else:
        momentum = []
    trace = {
        "t": tr.t.tolist(),
        "swing_foot_x": (tr.points[:, 0, 0] - 0.0).tolist(),
        "swing_foot_z": tr.points[:, 0, 2].tolist(),
        "angular_momentum": momentum,
        "joints": {n: tr.x[:, k].tolist() for k, n in enumerate(robot.state_names[:nq])},
        "torques": {n: tr.torque[:, k].tolist() for k, n in enumerate(robot.joint_names)},
    }
    summary = {
        "law": s.robot_params.law,
        "residual": fp.residual,
        "iterations": fp.iterations,
        "residual_history": fp.history,
        "period_s": i.period,
        "speed_mps": i.speed,
        "step_length_m": i.step_length,
        "positive_work_J": i.positive_work,
        "impact_loss_J": i.impact_loss,
        "min_angular_momentum": i.extras.get("min_angular_momentum", np.nan),
        "J0_J_per_m": sum(i.positive_work.values()) / i.step_length,
        "floquet_abs": eig.tolist(),
        "max_floquet": float(eig[0]),
        "u": u.tolist(),
        "trace": trace,
    }
    log.info(
        "limit cycle (%s law): |P(x) - x| = %.2e; period %.4f s, speed %.4f m/s, max |Floquet| %.3f",
        s.robot_params.law,
        fp.residual,
        i.period,
        i.speed,
        eig[0],
    )
    return table, summary


def stage_terrain_evaluation(s: StudyConfig, lc: Artifact) -> tuple[pd.DataFrame, dict]:
    t = asdict(s.evaluation.terrain)
    settings = dict(s.engine.settings)
    if t["engine_tolerance"] is not None:
        settings["tolerance"] = t["engine_tolerance"]
    spec = TrialSpec(
        s.robot.name,
        dict(s.robot.params),
        s.engine.name,
        settings,
        tuple(lc.table["x_star"]),
        tuple(lc.summary["u"]),
        float(lc.summary["step_length_m"]),
        t,
    )
    tasks = [(k, i) for k in t["kinds"] for i in range(t["n_terrains"])]
    if t["replay_csv"]:
        tasks.append(("replay", 0))
    t0 = time.perf_counter()
    ex = LocalExecutor(spec, s.executor.workers, s.executor.retries, fn=run_trial)
    try:
        rows = ex.map(tasks)
    finally:
        ex.close()
    wall = time.perf_counter() - t0
    replay = next((r.pop("per_step") for r in rows if "per_step" in r), None)
    table = pd.DataFrame(rows)
    stats = {}
    for kind, g in table.groupby("kind", sort=False):
        stats[kind] = steps_to_fall_statistics(g["steps"].to_numpy(), t["max_steps"])
        stats[kind]["reasons"] = {str(r): int(n) for r, n in g.loc[~g["finished"], "reason"].value_counts().items()}
        per_step_l = np.concatenate([np.asarray(v, float) for v in g["per_step_min_angular_momentum"]])
        per_step_loss = np.concatenate([np.asarray(v, float) for v in g["per_step_impact_loss_J"]])
        stats[kind]["min_angular_momentum"] = float(per_step_l.min()) if per_step_l.size else np.nan
        stats[kind]["median_step_min_angular_momentum"] = float(np.median(per_step_l)) if per_step_l.size else np.nan
        stats[kind]["mean_impact_loss_J"] = float(per_step_loss.mean()) if per_step_loss.size else np.nan
        log.info(
            "terrain %s: mean %.0f steps, median %.0f, min %d, max %d, %d of %d finished",
            kind,
            stats[kind]["mean"],
            stats[kind]["median"],
            stats[kind]["min"],
            stats[kind]["max"],
            stats[kind]["finished"],
            stats[kind]["trials"],
        )
    summary = {
        "statistics": stats,
        "trials": len(rows),
        "steps_total": int(table["steps"].sum()),
        "evaluation_wall_s": wall,
        "workers": s.executor.workers,
        "steps_per_second": float(table["steps"].sum() / wall) if wall > 0 else np.nan,
        "replay": replay,
    }
    return table, summary


def follow_orbit(
    step_map,
    x_flat: np.ndarray,
    u: np.ndarray,
    change: float,
    increment: float,
    tolerance: float,
    max_iterations: int,
    fd_step: float,
):
    """The periodic orbit of a constant step change (every footfall ``change`` higher), followed from the
    flat ground's orbit ``x_flat`` by Newton at every ``increment`` of the change, each from the last
    orbit (natural-parameter continuation). LimitCycleError says the last change reached."""
    n = max(1, int(np.ceil(abs(change) / increment - 1e-9)))
    x, reached = np.asarray(x_flat, float).copy(), 0.0
    for level in np.linspace(0.0, change, n + 1)[1:]:
        try:
            fp = fixed_point(step_map, x, u, np.array([level]), tolerance, max_iterations, fd_step)
        except LimitCycleError as err:
            raise LimitCycleError(
                f"no periodic orbit found beyond {reached:+.4f} m per step (at {level:+.4f}: {err})"
            ) from err
        x, reached = fp.x, level
    return fp


def stage_efficiency(step_map, s: StudyConfig, lc: Artifact) -> tuple[pd.DataFrame, dict]:
    """J0 on the periodic orbit of each constant step change (every footfall ``change`` higher).

    The orbit is looked for two ways: Newton from where 30 steps up (or down) the staircase from the
    flat orbit end, when they stay up; else by continuation in the step change from the flat orbit
    (Newton at every ``efficiency_increment``, each from the last orbit), so an orbit is found whether
    or not the gait can walk onto it. It is stable when its largest Floquet multiplier is below 1.
    """
    u = np.array(lc.summary["u"])
    x_star = lc.table["x_star"].to_numpy(float)
    c, inc, tol = s.limit_cycle, s.evaluation.terrain.efficiency_increment, s.evaluation.terrain.efficiency_tolerance
    rows = []
    for change in s.evaluation.terrain.efficiency_changes:
        w = np.array([change])
        row = {
            "step_change_m": change,
            "J0_J_per_m": np.nan,
            "stable": False,
            "max_floquet": np.nan,
            "speed_mps": np.nan,
            "walks_onto_it": False,
            "found_by": "",
            "x_orbit": None,
            "note": "",
        }
        notes, fp = [], None
        x = x_star.copy()
        for _ in range(30):
            x, info = step_map.step(x, u, w)
            if info.outcome is not Outcome.STEP:
                notes.append(f"walking onto it from flat ground: {info.reason}")
                break
        else:
            row["walks_onto_it"] = True
            try:
                fp, row["found_by"] = (
                    fixed_point(step_map, x, u, w, tol, c.max_iterations, c.fd_step),
                    "walking onto it",
                )
            except LimitCycleError as err:
                notes.append(f"Newton from the state walked to: {err}")
        if fp is None:
            try:
                fp, row["found_by"] = (
                    follow_orbit(step_map, x_star, u, change, inc, tol, c.max_iterations, c.fd_step),
                    "continuation",
                )
            except LimitCycleError as err:
                notes.append(f"continuation: {err}")
        if fp is not None:
            A = jacobian(lambda z: step_map.step(z, u, w)[0], fp.x, c.fd_step)
            rho = float(np.max(np.abs(np.linalg.eigvals(A))))
            i = fp.info
            row.update(
                J0_J_per_m=sum(i.positive_work.values()) / i.step_length,
                stable=rho < 1.0,
                max_floquet=rho,
                speed_mps=i.speed,
                x_orbit=fp.x.tolist(),
            )
            if rho >= 1.0:
                notes.append("periodic but unstable")
        row["note"] = "; ".join(n[:200] for n in notes)
        rows.append(row)
        log.info(
            "efficiency at %+.3f m per step: %s",
            change,
            f"J0 {row['J0_J_per_m']:.2f} J/m (found by {row['found_by']})"
            if row["stable"]
            else row["note"] or "unstable",
        )
    return pd.DataFrame(rows), {
        "changes": list(s.evaluation.terrain.efficiency_changes),
        "increment_m": inc,
        "tolerance": tol,
    }


def run_gait_study(ctx) -> None:
    """Run (or read from the store) the gait-study stages into ``ctx.run.artifacts``."""
    study, run = ctx.study, ctx.run
    configs = stage_configs(study)
    upstream, start = {}, None
    if starts_from_nominal(study.design.gait):
        # the Nominal gait first (read from the store when a sweep's Nominal job has designed it), then this one from it
        nominal = _nominal_study(study)
        start = ctx.stage(
            GAIT_STAGES["gait_design"],
            stage_configs(nominal)["gait_design"],
            {},
            lambda k: stage_gait_design(ctx.step_map, nominal),
        )
        run.artifacts["nominal_gait_design"] = run.artifacts.pop("gait_design")
        upstream = {"start": start}
    gd = ctx.stage(
        GAIT_STAGES["gait_design"],
        configs["gait_design"],
        upstream,
        lambda k: stage_gait_design(ctx.step_map, study, start),
    )
    unmet = unmet_text(gd.table, study.design.gait)
    if unmet:  # on every run, from the store too: the trials below walk this gait, not one the constraints admit
        log.warning(
            "the gait %s (%s, artifact gait_design/%s) %s outside its constraints: %s. %s. The limit cycle "
            "and the trials walk this gait as it is; it is not a gait the design's constraints admit "
            "(design.gait.constraint_tolerance = %g)",
            "design" if study.design.gait.optimize else "as given",
            study.design.name,
            gd.key,
            "stopped" if study.design.gait.optimize else "(not optimized) lies",
            unmet,
            gd.summary["status"],
            study.design.gait.constraint_tolerance,
        )
    lc = ctx.stage(
        GAIT_STAGES["limit_cycle"],
        configs["limit_cycle"],
        {"gait_design": gd},
        lambda k: stage_limit_cycle(ctx.step_map, study, gd),
    )
    ctx.stage(
        GAIT_STAGES["terrain_evaluation"],
        configs["terrain_evaluation"],
        {"limit_cycle": lc},
        lambda k: stage_terrain_evaluation(study, lc),
    )
    ctx.stage(
        GAIT_STAGES["efficiency"],
        configs["efficiency"],
        {"limit_cycle": lc},
        lambda k: stage_efficiency(ctx.step_map, study, lc),
    )
