"""The 3-D walker study's gait: the limit cycle at the target speed, step length and width, and a traced
step of it. ``legsim robot=walker3d`` runs these in place of the core's limit cycle, then the controller
family's stages (``pipeline.orchestration.run_study``; push-off by default).

The spec's nested search (a Newton search for the fixed point inside an outer search over the
hip flexion target phi_hf and the push-off offset tau_p that meets speed and step length) is
solved here as one system: unknowns = the section state (its stance abduction is the previous
step's phi_ha, so it equals phi_ha on the cycle) and (phi_hf, tau_p, phi_ha); equations =
periodicity of the section state, speed, step length and step width on target. Its solution is
the nested search's; the joint form needs one trust-region least-squares solve
(``scipy.optimize.least_squares``, finite-difference Jacobian) instead of a Newton solve per outer
iterate.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import asdict

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from pipeline.limit_cycle import LimitCycleError, fixed_point, jacobian
from pipeline.orchestration import StageDef, model_config

log = logging.getLogger("pipeline")

# unknowns z = [x without the stance abduction (5), phi_hf, tau_p, phi_ha]
_X_FREE = (0, 1, 3, 4, 5)  # ankle roll, hip flexion, ankle pitch rate, ankle roll rate, hip flexion rate
_LOWER = np.array([-0.6, -1.5, 0.1, -3.0, -15.0, 0.1, -300.0, -0.4])
_UPPER = np.array([0.6, 1.5, 4.0, 3.0, 15.0, 1.5, 300.0, 0.4])
_SCALE = np.array([0.1, 0.3, 0.5, 0.5, 1.0, 0.3, 20.0, 0.05])
_FAILED = 10.0  # residual entries of a step that falls (the solver backs off)


def _unpack(z: np.ndarray, u_rest: np.ndarray):
    x = np.empty(6)
    x[list(_X_FREE)] = z[:5]
    x[2] = z[7]
    u = u_rest.copy()
    u[0], u[4], u[1] = z[5], z[6], z[7]
    return x, u


def find_gait(step_map, x0, u0, targets, tolerance: float = 1e-10, max_evaluations: int = 2000):
    """The gait at targets (speed m/s, step length m, step width m) from a guess (x0, u0).

    Returns (x*, u*, info of the step from x*, max residual, step-map evaluations, seconds).
    Raises LimitCycleError if the residual stays above ``tolerance``.
    """
    v_t, L_t, W_t = targets
    w = step_map.zero_disturbance()
    u_rest = np.asarray(u0, float).copy()
    n = [0]
    falls: Counter = Counter()  # the search's steps that fell, by reason (where they cluster, the gait may end)

    def residual(z):
        x, u = _unpack(z, u_rest)
        xn, info = step_map.step(x, u, w)
        n[0] += 1
        if not info.ok:
            falls[info.reason or "a fall"] += 1
            return np.full(8, _FAILED)
        d = xn - x
        return np.array([*d[list(_X_FREE)], info.speed - v_t, info.step_length - L_t, info.step_width - W_t])

    x0 = np.asarray(x0, float)
    z0 = np.clip(np.array([*x0[list(_X_FREE)], u0[0], u0[4], u0[1]]), _LOWER + 1e-9, _UPPER - 1e-9)
    t0 = time.perf_counter()
    sol = least_squares(
        residual,
        z0,
        method="trf",
        bounds=(_LOWER, _UPPER),
        x_scale=_SCALE,
        diff_step=1e-7,
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=max_evaluations,
    )
    seconds = time.perf_counter() - t0
    x, u = _unpack(sol.x, u_rest)
    xn, info = step_map.step(x, u, w)
    r = float(np.max(np.abs(residual(sol.x))))
    if not info.ok or r > tolerance:
        # stopped on its own step tests just above the tolerance: the step map's integration noise, not the guess
        # (on the slow gait with a 200 N m/rad ankle spring the noise at 1e-10 is about 1e-10: 2.7e-10 there)
        noise = info.ok and sol.status in (2, 3, 4) and r < 100 * tolerance
        reason, k = falls.most_common(1)[0] if falls else (None, 0)
        if noise:
            hint = (
                "the search stalled near the tolerance, where the step map's own integration noise may lie: tighten "
                "engine.settings.tolerance (1e-12 where 1e-10 stalls at 2.7e-10) or relax limit_cycle.tolerance"
            )
        elif falls and info.ok:
            # it ended on a step that walks beside steps that fell: pinned against the fall, not lost far from a gait
            hint = (
                f"{sum(falls.values())} of its steps fell (most: '{reason}', {k}), so it may have stopped at the "
                f"edge of the region where the step falls, and these parameters may have no gait at the targets; "
                f"continue a gait towards them in small steps to find where it ends (python -m "
                f"studies.walker3d.continuation), or give a guess nearer the gait (robot.params.x_guess, u_guess)"
            )
        else:
            hint = "give a guess nearer the gait (robot.params.x_guess, u_guess)" + (
                f"; its last step fell ('{info.reason or reason}')" if not info.ok else ""
            )
        raise LimitCycleError(
            f"walker3d gait search from the config's guess did not reach targets {targets}: max residual "
            f"{r:.2e} > limit_cycle.tolerance={tolerance:g} after {n[0]} steps ({sol.message}); {hint}"
        )
    return x, u, info, r, n[0], seconds


def floquet(step_map, x, u, fd_step: float) -> np.ndarray:
    """|eigenvalues| of the uncontrolled step map's Jacobian at (x, u), largest first."""
    w = step_map.zero_disturbance()

    def P(z):
        xn, info = step_map.step(z, u, w)
        if not info.ok:
            raise LimitCycleError(f"a finite-difference step fell ({info.reason}); reduce limit_cycle.fd_step")
        return xn

    return np.sort(np.abs(np.linalg.eigvals(jacobian(P, np.asarray(x, float), fd_step))))[::-1]


def strike_state(step_map, x_mid, u, w=None) -> np.ndarray:
    """The section state at the strike (robot.strike_state_names: just before the impact) of the step from the
    mid-stance state x_mid under the disturbance w (default none): the last traced row before double support."""
    tr, _, info, _ = step_map.trace(x_mid, u, step_map.zero_disturbance() if w is None else w)
    if not info.ok:
        raise LimitCycleError(f"the gait's step from mid-stance fell ({info.reason})")
    k = int(np.flatnonzero(tr[:, 1] == 0)[0]) - 1  # the row at the strike event, before the impact
    robot = step_map.robot
    x = np.empty(len(robot.strike_state_names))
    robot.section_state(np.ascontiguousarray(tr[k, 2:]), x)  # the robot's kernel reads the section from len(x)
    return x


def swing_hip_settling(table: pd.DataFrame, phi_hf: float, period: float, band: float = 0.02) -> dict:
    """How the swing hip reaches its target on one traced step of the cycle (spec section 2: the gains
    must make it settle "within 90 % of the stance period").

    Rows are placed by their time since the strike (rows before it a period later), so a trace that starts at
    mid-stance and one that starts at the strike read the same (the coordinates are by role, and the
    legs swap at the strike). The swing runs from the end of double support to the next strike.
    Settled: from the last time |q_hf - phi_hf| exceeds ``band`` times the swing's excursion (|q_hf -
    phi_hf| at toe-off; a 2 % settling band) on, interpolated linearly between the trace's samples (the
    integrator's steps, up to about 0.03 s apart; ``settles`` False: still outside the band at the strike,
    as the spring-like hip is); times are fractions of the step period from the strike
    (our reading of "stance period": the stance leg's single support plus the double support before it).
    """
    t, ph, q = (table[c].to_numpy(float) for c in ("t", "phase", "q_hip_flexion"))
    ds = np.flatnonzero(ph == 0)
    if not len(ds):
        raise ValueError("swing_hip_settling: the trace has no double support (phase 0) row")
    first = int(ds[0])
    strike = t[first]
    before = (t < strike) | ((t == strike) & (np.arange(len(t)) < first))  # the pre-impact row shares the strike's t
    rel = np.where(before, t - strike + period, t - strike)  # a row at t = strike + period stays at the end
    ds_end = float(np.max(rel[ph == 0]))
    order = np.argsort(rel, kind="stable")
    swing = order[rel[order] > ds_end]
    rs, err = rel[swing], q[swing] - phi_hf
    excursion = float(abs(err[0]))
    outside = np.flatnonzero(np.abs(err) > band * excursion)
    crossings = np.flatnonzero(np.diff(np.sign(err)) != 0)
    settles = not len(outside) or outside[-1] + 1 < len(rs)
    if not len(outside):
        settled = float(rs[0])
    elif not settles:
        settled = float(rs[-1])  # still outside the band at the strike
    else:  # between the last sample outside and the next (the trace's samples are the integrator's steps)
        i, lim = int(outside[-1]), band * excursion
        a, b = abs(err[i]), abs(err[i + 1])
        settled = float(rs[i] + (a - lim) / (a - b) * (rs[i + 1] - rs[i]))
    if len(crossings):
        i = int(crossings[0])
        first_on = float(rs[i] + err[i] / (err[i] - err[i + 1]) * (rs[i + 1] - rs[i])) / period
    else:
        first_on = None
    return {
        "toe_off": ds_end / period,
        "first_on_target": first_on,
        "overshoot_rad": float(np.max(np.sign(-err[0]) * err)),
        "excursion_rad": excursion,
        "band": band,
        "settles": bool(settles),
        "settled": settled / period,
        "error_at_strike_rad": float(err[-1]),
    }


def _midstance_step_map(ctx):
    """The walker on the mid-stance section (where the gait search runs), on the study's engine and settings."""
    from plants import make_robot
    from plants.engines import make_step_map

    s = ctx.study
    return make_step_map(
        make_robot(s.robot.name, {**ctx.robot_params(), "section": "midstance"}), s.engine.name, **s.engine.settings
    )


def stage_walker_limit_cycle(ctx) -> tuple[pd.DataFrame, dict]:
    """The gait (found on the mid-stance section) and its fixed point on the controller's section."""
    s = ctx.study
    sm = ctx.step_map
    robot = sm.robot
    targets = robot.targets
    at_strike, per_input = robot.params.section == "strike", robot.params.section == "per_input"
    search = _midstance_step_map(ctx) if at_strike or per_input else sm
    x, u, info, r, n, seconds = find_gait(
        search, search.robot.x_guess(), robot.u_guess(), targets, s.limit_cycle.tolerance
    )
    extra = {}
    if per_input:
        # the state just before the impact is the first half step's end from the mid-stance fixed point
        xs, half = sm.half_step(x, u, sm.zero_disturbance())
        if not half.ok:
            raise LimitCycleError(f"the gait's step from mid-stance to the strike failed: {half.reason}")
        z = robot.per_input_state(x, xs, u)
        zn, info = sm.step(z, u, sm.zero_disturbance())
        extra = {"x_star_midstance": x.tolist(), "residual_midstance": r}
        x, r = z, float(np.max(np.abs(zn - z)))
    if at_strike:
        # the cycle's state at the strike, then Newton on the strike section's map (its Jacobian minus I is regular:
        # the directions the mid-stance state does not span, the swing abduction and the sole's height, map to 0)
        x0 = strike_state(search, x, u)
        if robot.params.period_in_state:  # the strike state's sensor: the period of the step that ended there
            x0 = np.append(x0, info.period)
        fp = fixed_point(
            sm,
            x0,
            u,
            sm.zero_disturbance(),
            s.limit_cycle.tolerance,
            s.limit_cycle.max_iterations,
            s.limit_cycle.fd_step,
        )
        extra = {
            "x_star_midstance": x.tolist(),
            "residual_midstance": r,
            "residual": fp.residual,
            "strike_newton_iterations": fp.iterations,
        }
        x, info, r = fp.x, fp.info, fp.residual
    mult = floquet(sm, x, u, s.limit_cycle.fd_step)
    work = info.positive_work
    table = pd.DataFrame({"state": list(robot.state_names), "x_star": x})
    summary = {
        "gait": robot.params.gait,
        "targets": {"speed_mps": targets[0], "step_length_m": targets[1], "step_width_m": targets[2]},
        "residual": r,
        "evaluations": n,
        "search_s": seconds,
        "x_star": x.tolist(),
        "u_star": u.tolist(),
        "u_full": u.tolist(),
        "inputs": list(robot.input_names),
        "period_s": info.period,
        "speed_mps": info.speed,
        "step_length_m": info.step_length,
        "step_width_m": info.step_width,
        "phase_durations_s": {
            "double_support": info.extras["time_double_support"],
            "foot_flat": info.extras["time_foot_flat"],
            "on_toe": info.extras["time_on_toe"],
        },
        "heel_rose": bool(info.extras["heel_rose"]),
        "impact_loss_J": info.impact_loss,
        "positive_work_J": work,
        "positive_work_by_joint_J": {
            "hip": work["hip"],
            "ankle": work["ankle_pitch"] + work["trailing_ankle_pitch"],
            "ankle_roll": work["ankle_roll"] + work["trailing_ankle_roll"],
        },
        "floquet_abs": mult.tolist(),
        "max_floquet": float(mult[0]),
        "section": robot.params.section,
        **extra,
    }
    log.info(
        "walker3d %s gait: %.4f m/s, step %.4f m, width %.4f m, period %.4f s (residual %.1e, %d steps, %.1f s); "
        "largest Floquet multiplier %.3f",
        robot.params.gait,
        info.speed,
        info.step_length,
        info.step_width,
        info.period,
        r,
        n,
        seconds,
        mult[0],
    )
    return table, summary


def stage_gait_trace(ctx, lc) -> tuple[pd.DataFrame, dict]:
    """One step of the gait, sampled at every integrator step and event, with torques and contact forces."""
    sm = ctx.step_map
    robot = sm.robot
    x, u = np.asarray(lc.summary["x_star"]), np.asarray(lc.summary["u_star"])
    if ctx.study.engine.name != "compiled":  # only the compiled engine traces a step
        from plants.engines import make_step_map

        sm = make_step_map(robot, "compiled")
    tr, x_next, info, p = sm.trace(x, u, sm.zero_disturbance())
    q_names = [f"q_{n}" for n in robot.coordinate_names]
    v_names = [f"v_{n}" for n in robot.coordinate_names]
    na = len(robot.joint_names)
    cols = [
        "t",
        "phase",
        *q_names,
        *v_names,
        *(f"work_{j}" for j in robot.joint_names),
        *(f"net_work_{j}" for j in robot.joint_names),
    ]
    table = pd.DataFrame(tr, columns=cols)
    quantities = sm.quantities(tr, p)
    for j, name in enumerate(robot.joint_names):
        table[f"torque_{name}"] = quantities["torque"][:, j]
    for c, axis in enumerate("xyz"):
        table[f"grf_{axis}"] = quantities["ground_reaction"][:, c]
    table["trailing_toe_fz"] = quantities["trailing_toe_fz"]
    table["heel_fz"] = quantities["heel_fz"]
    # the stance ankle's roll just after the strike (the first double-support row): the roll law's rest state
    ds = np.flatnonzero(table["phase"].to_numpy() == 0)
    after = (
        {
            "ankle_roll": float(table["q_ankle_roll"].iloc[ds[0]]),
            "ankle_roll_rate": float(table["v_ankle_roll"].iloc[ds[0]]),
            "t": float(table["t"].iloc[ds[0]]),
        }
        if len(ds)
        else None
    )
    summary = {
        "rows": len(table),
        "period_s": info.period,
        "x_next": x_next.tolist(),
        # (on section per_input the traced step is a whole step from the mid-stance part of x)
        "residual_after_one_step": float(np.max(np.abs(x_next - x[: len(x_next)]))),
        "n_actuators": na,
        "after_strike": after,
    }
    return table, summary


def apply_cycle_params(ctx, trace) -> None:
    """Robot parameters the spec defines by the limit cycle: the ankle roll law's theta0 and thetadot0 are the
    stance ankle's roll angle and rate just after heel strike (when the config leaves them null)."""
    p, after = ctx.study.robot_params, trace.summary["after_strike"]
    values = {}
    if p.roll_rest_angle is None:
        values["roll_rest_angle"] = after["ankle_roll"]
    if p.roll_rest_rate is None:
        values["roll_rest_rate"] = after["ankle_roll_rate"]
    if values:
        ctx.set_params(**values)
        log.info(
            "ankle roll law: rest angle %.5f rad, rate %.5f rad/s (the cycle's, just after heel strike)",
            after["ankle_roll"],
            after["ankle_roll_rate"],
        )


_CODE = ("studies.walker3d.gait", "pipeline.limit_cycle")
GAIT_STAGES = {
    "limit_cycle": StageDef("limit_cycle", 3, _CODE, model=True),
    "gait_trace": StageDef("gait_trace", 3, _CODE),
}


def limit_cycle(ctx):
    """The gait and a traced step of it (artifacts limit_cycle and gait_trace); the roll law's rest state from the
    trace. The limit_cycle artifact is the one the controller's stages read."""
    s = ctx.study
    lc = ctx.stage(
        GAIT_STAGES["limit_cycle"],
        {**model_config(s), "limit_cycle": asdict(s.limit_cycle)},
        {},
        lambda k: stage_walker_limit_cycle(ctx),
    )
    trace = ctx.stage(GAIT_STAGES["gait_trace"], {}, {"limit_cycle": lc}, lambda k: stage_gait_trace(ctx, lc))
    apply_cycle_params(ctx, trace)
    return lc
