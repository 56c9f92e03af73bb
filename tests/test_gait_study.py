"""The planar biped gait study: zero dynamics, the gait design's constraints, terrain bouts, the stages."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import compose, robot_from_conf
from studies.planar_biped.terrain import Terrain, seeded_terrains
from plants import Outcome
from plants.engines import make_step_map
from plants.planar_biped.bezier import bernstein
from plants.planar_biped.robot import H0, I_ALPHA0, I_ALPHA1, I_U, N_OUT, PHASE

ROBOT, U_GAIT = robot_from_conf("planar_biped")


@pytest.fixture(scope="module")
def sm():
    return make_step_map(ROBOT, "compiled", tolerance=1e-11)


@pytest.fixture(scope="module")
def sm_designed():
    """The step map with phase_start = designed (tau = 0 at the gait's theta_min)."""
    from dataclasses import replace

    from plants import make_robot

    return make_step_map(
        make_robot("planar_biped", vars(replace(ROBOT.params, phase_start="designed"))), "compiled", tolerance=1e-11
    )


def _outputs(x, p):
    par = ROBOT.params
    M = par.bezier_degree
    th_min, th_max = p[I_U + N_OUT * (M - 1) : I_U + N_OUT * (M - 1) + 2]
    s = (PHASE @ x[:5] - th_min) / (th_max - th_min)
    b0, b1, b2 = np.empty(M + 1), np.empty(M + 1), np.empty(M + 1)
    bernstein(M, min(1.0, max(0.0, s)), b0, b1, b2)
    alpha = np.column_stack(
        [
            p[I_ALPHA0 : I_ALPHA0 + N_OUT],
            p[I_ALPHA1 : I_ALPHA1 + N_OUT],
            np.asarray(p[I_U : I_U + N_OUT * (M - 1)]).reshape(N_OUT, M - 1),
        ]
    )
    return H0 @ x[:5] - alpha @ b0


def test_the_full_law_keeps_the_outputs_on_the_virtual_constraints(sm):
    """Design law (input-output linearization): after the reset y = 0, and it stays 0 along the step (the zero "
    "dynamics)."""
    from types import SimpleNamespace

    from studies.planar_biped.gait_design import GaitProblem

    cfg = SimpleNamespace(sample_interval=0.01, Q_position=1.0, Q_velocity=0.1, R_torque=1e-4)
    problem = GaitProblem(sm, cfg)
    tr = problem.trace(ROBOT.x_guess(), U_GAIT)
    assert tr.info.ok
    tau = ROBOT.tau(tr.x[:, :5], U_GAIT)
    inside = (tau >= 0.0) & (tau <= 1.0)
    assert inside.sum() > 20
    y = np.array([_outputs(x, tr.p) for x in tr.x[inside]])
    assert np.max(np.abs(y)) < 1e-7, np.max(np.abs(y))
    # the study's PD law does not: its outputs leave zero along the step
    tr_pd = sm.trace(ROBOT.x_guess(), U_GAIT, [0.0], dt=0.01)
    y_pd = np.array([_outputs(x, tr_pd.p) for x in tr_pd.x[1:-1]])
    assert np.max(np.abs(y_pd)) > 1e-4


def test_terrain_bout_on_flat_ground_is_the_plain_bout(sm):
    K = np.zeros((len(U_GAIT), ROBOT.nx))
    idx = np.arange(len(U_GAIT))
    x = ROBOT.x_guess()
    steps, outcome, reason, work, speed = sm.bout(x, x, U_GAIT, K, (-1e9, 1e9), idx, np.zeros((25, 1)))
    steps_t, outcome_t, _, records, feet = sm.bout_terrain(x, x, U_GAIT, K, (-1e9, 1e9), idx, Terrain([], []), 25)
    assert steps == steps_t == 25 and outcome is outcome_t is Outcome.STEP
    np.testing.assert_allclose(records[:, 3].mean(), speed, rtol=1e-12)
    np.testing.assert_allclose(np.diff(feet[:, 0]), records[:-1, 1], rtol=1e-12)
    assert np.all(feet[:, 1] == 0.0)


def test_the_swing_foot_lands_only_ahead_of_the_stance_foot(sm):
    """The strike guard is the HZD switching surface: after a step down the swing foot starts above the
    stance foot, and a step up that follows (landing height above where the foot starts) is a landing
    ahead, not a strike at lift-off; a foot still below the landing height when it passes the stance
    foot scuffs there (into the riser). The drake engine agrees."""
    x = ROBOT.x_guess()
    for _ in range(3):
        x, _ = sm.step(x, U_GAIT, [0.0])
    x_down, info = sm.step(x, U_GAIT, [-0.03])
    assert info.ok
    drake = make_step_map(ROBOT, "drake", accuracy=1e-10)
    for up in (0.031, 0.035):  # the foot starts 3 cm above the stance foot and lands 3.1 / 3.5 cm above it
        _, info_up = sm.step(x_down, U_GAIT, [up])
        assert info_up.ok and info_up.step_length > 0.25, (up, info_up)
        _, info_drake = drake.step(x_down, U_GAIT, [up])
        assert info_drake.ok and info_drake.step_length == pytest.approx(info_up.step_length, abs=1e-5)
    tr = sm.trace(x, U_GAIT, [0.0], dt=0.005)
    tau = ROBOT.tau(tr.x[:, :5], U_GAIT)
    clearance = np.interp(0.5, tau, tr.points[:, 0, 2])
    _, info_riser = sm.step(x, U_GAIT, [clearance + 0.03])  # higher than the foot passes the stance foot
    assert info_riser.fell and info_riser.reason == "scuffed"


def test_the_recorded_angular_momentum_is_drakes_about_the_stance_foot(sm):
    """(M v)[0], the stance shin's generalized momentum, is the angular momentum about the stance foot
    (Drake's spatial momentum about that point, rotor inertia aside); each step records its minimum, the
    trace's lowest sample within the integrator's sampling; per step of a bout, with the impact loss."""
    from plants.engines.drake import PlantModel

    model = PlantModel(ROBOT)
    plant, ctx = model.plant, model.plant.CreateDefaultContext()
    m = sm.module
    D = np.empty((m.NV, m.NV + 1))
    rng = np.random.default_rng(1)
    for _ in range(4):
        x = ROBOT.x_guess() + 0.05 * rng.standard_normal(ROBOT.nx)
        plant.SetPositions(ctx, x[:5])
        plant.SetVelocities(ctx, x[5:])
        L = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, np.zeros(3)).rotational()
        assert abs(L[0]) < 1e-12 and abs(L[2]) < 1e-12  # planar: about y alone
        assert m._pivot_momentum(x, D) == pytest.approx(L[1], rel=1e-10, abs=1e-10)
    x = ROBOT.x_guess()
    _, info = sm.step(x, U_GAIT, [0.0])
    tr = sm.trace(x, U_GAIT, [0.0], dt=2e-4, max_samples=5000)  # samples 0.2 ms apart: within ~1e-6 of the true minimum
    dense = min(m._pivot_momentum(np.ascontiguousarray(xk), D) for xk in tr.x)
    assert 0.0 < dense - 1e-6 <= info.extras["min_angular_momentum"] <= dense + 1e-3 * abs(dense)
    K = np.zeros((len(U_GAIT), ROBOT.nx))
    steps, outcome, _, records = sm.bout_records(x, x, U_GAIT, K, (-1e9, 1e9), np.arange(len(U_GAIT)), np.zeros((3, 1)))
    assert steps == 3 and np.all(records[:, 5] > 0.0) and np.all(records[:, 4] > 0.0)
    assert records[0, 5] == pytest.approx(info.extras["min_angular_momentum"], rel=1e-12)
    assert records[0, 4] == pytest.approx(info.impact_loss, rel=1e-12)


def test_terrain_bout_lands_every_foot_on_the_profile(sm):
    """On sloped terrain each stance foot is where the profile is (the landing height is iterated to agree)."""
    terrain = seeded_terrains("sloped", 1, 3, length=40.0, max_change=0.02, min_interval=0.25, max_interval=0.75)[0]
    K = np.zeros((len(U_GAIT), ROBOT.nx))
    x = ROBOT.x_guess()
    steps, outcome, reason, records, feet = sm.bout_terrain(
        x, x, U_GAIT, K, (-1e9, 1e9), np.arange(len(U_GAIT)), terrain, 30
    )
    assert steps >= 5, (steps, outcome, reason)
    np.testing.assert_allclose(feet[:, 1], terrain.height_at(feet[:, 0]), atol=2e-9)
    assert np.ptp(feet[:, 1]) > 0.005  # it did walk up and down


def test_terrain_bout_finds_the_landing_where_a_fixed_point_update_oscillates(sm_designed):
    """The study's sloped terrain (seed 0, terrain 4): the step length changes by metres per metre of landing
    height, so 'take the height where the foot landed' oscillates; the bracketed secant finds every landing
    (eight plain-and-secant tries had called step 114 a riser on this course, with phase_start = designed; with
    impact the starting gait scuffs in step 126 of this course, a fall that does not test the landing search)."""
    sm = sm_designed
    terrain = seeded_terrains("sloped", 5, 0, length=300.0, max_change=0.04, min_interval=0.25, max_interval=0.75)[4]
    K = np.zeros((len(U_GAIT), ROBOT.nx))
    x = ROBOT.x_guess()
    steps, outcome, reason, _, feet = sm.bout_terrain(
        x, x, U_GAIT, K, (-1e9, 1e9), np.arange(len(U_GAIT)), terrain, 300
    )
    assert steps == 300 and outcome is Outcome.STEP, (steps, reason)
    np.testing.assert_allclose(feet[:, 1], terrain.height_at(feet[:, 0]), atol=1e-9)


def test_terrain_bout_hits_a_riser_where_the_foot_comes_down_on_an_edge(sm):
    """A stepped profile with a riser just where the foot lands: the landing height cannot agree."""
    K = np.zeros((len(U_GAIT), ROBOT.nx))
    x = ROBOT.x_guess()
    _, _, _, records, _ = sm.bout_terrain(x, x, U_GAIT, K, (-1e9, 1e9), np.arange(len(U_GAIT)), Terrain([], []), 1)
    length = records[0, 1]
    terrain = Terrain([length - 0.005], [0.03])  # 3 cm up, 5 mm before the flat-ground landing point
    steps, outcome, reason, _, _ = sm.bout_terrain(x, x, U_GAIT, K, (-1e9, 1e9), np.arange(len(U_GAIT)), terrain, 3)
    assert steps == 0 and outcome is Outcome.FALL and reason == "hit_riser"


def test_gait_design_reports_the_constraints_it_reached(sm):
    """A short design run: the constraint table is the problem's own evaluation at the solution, and
    the periodicity residual it reports is the step map's, re-simulated on the Drake reference engine."""
    from studies.planar_biped.gait_design import GaitProblem, solve_gait
    from pipeline.schema import validate

    study = validate(
        compose(
            [
                "robot=planar_biped",
                "controller=hzd_bezier",
                "design=hzd_nominal",
                "evaluation=terrain",
                "design.gait.max_iterations=5",
            ]
        )
    )
    problem = GaitProblem(sm, study.design.gait)
    sol = solve_gait(problem, U_GAIT, ROBOT.x_guess(), log=lambda *_: None)
    lo, hi = problem.bounds()
    values = np.array([c["value"] for c in sol.constraints])
    np.testing.assert_allclose(values, problem.vector(np.r_[sol.u, sol.theta_dot])[1:])
    viol = np.maximum(lo - values, values - hi).clip(min=0.0)
    assert sol.max_violation == pytest.approx(viol.max())
    assert len(sol.constraints) == len(problem.constraint_names()) == len(lo)
    # the phase range is held (fixed, the default), or a design variable within its bounds (free)
    np.testing.assert_array_equal(sol.u[-2:], U_GAIT[-2:])
    assert np.any(sol.u[:-2] != U_GAIT[:-2])
    free = validate(
        compose(
            [
                "robot=planar_biped",
                "controller=hzd_bezier",
                "design=hzd_nominal",
                "evaluation=terrain",
                "design.gait.max_iterations=2",
                "design.gait.phase_range=free",
            ]
        )
    )
    sol_free = solve_gait(GaitProblem(sm, free.design.gait), U_GAIT, ROBOT.x_guess(), log=lambda *_: None)
    a, b = free.design.gait.phase_bounds
    assert a <= -sol_free.u[-2] <= b and a <= sol_free.u[-1] <= b and np.any(sol_free.u[-2:] != U_GAIT[-2:])
    # x0 is the impact map of the end of a step on the zero dynamics: tau(x0) = 0 up to the reported violation
    assert abs(ROBOT.tau(sol.x0[:5], sol.u)) <= sol.max_violation + 1e-9
    # the design law on the Drake engine (no torque clipping) gives the reported periodicity residual
    par = ROBOT.params
    robot_full = type(ROBOT)(type(par)(**{**vars(par), "law": "full", "motor_torque_limit": 1e9 / par.gear_ratio}))
    x1, info = make_step_map(robot_full, "drake", accuracy=1e-11).step(sol.x0, sol.u, [0.0])
    assert info.ok
    assert np.max(np.abs(x1 - sol.x0)) == pytest.approx(sol.periodicity, rel=1e-3, abs=1e-8)


def test_the_gradient_on_threads_is_the_gradient_in_sequence(sm):
    """The robust cost's central differences on two threads: bit for bit the sequential ones (and
    the simulated-step count), so a design does not depend on executor.workers."""
    from studies.planar_biped.gait_design import GaitProblem
    from pipeline.schema import validate

    g = validate(
        compose(["robot=planar_biped", "controller=hzd_bezier", "design=hzd_robust_scaled", "evaluation=terrain"])
    ).design.gait
    one, two = GaitProblem(sm, g, robust="scaled", threads=1), GaitProblem(sm, g, robust="scaled", threads=2)
    z = one.initial_guess(U_GAIT, ROBOT.x_guess())
    J1 = one.jacobian(z)
    assert two.initial_guess(U_GAIT, ROBOT.x_guess()).tobytes() == z.tobytes()
    J2 = two.jacobian(z)
    assert np.all(np.isfinite(J1)) and np.any(J1[0] != 0.0)
    assert J1.tobytes() == J2.tobytes()
    assert one.evaluations == two.evaluations == 1 + (2 * one.n + 1) * (1 + 2 * len(g.robust_heights))


def test_the_given_gait_is_reported_not_optimized(sm):
    """design=hzd_given: the starting gait as it is, with its cost and constraints on the design law."""
    from studies.planar_biped.gait_design import GaitProblem, solve_gait
    from pipeline.schema import validate

    study = validate(compose(["robot=planar_biped", "controller=hzd_bezier", "design=hzd_given", "evaluation=terrain"]))
    problem = GaitProblem(sm, study.design.gait)
    sol = solve_gait(problem, U_GAIT, ROBOT.x_guess(), log=lambda *_: None)
    np.testing.assert_array_equal(sol.u, U_GAIT)
    assert sol.status.startswith("not optimized") and sol.history == []
    z0 = problem.initial_guess(U_GAIT, ROBOT.x_guess())
    np.testing.assert_allclose([c["value"] for c in sol.constraints], problem.vector(z0)[1:])
    assert sol.J0 == pytest.approx(problem.vector(z0)[0])


def test_efficiency_follows_the_orbit_of_each_step_change_from_the_flat_one(sm):
    """The efficiency table's orbits (Newton from 30 steps onto each staircase; continuation from the flat
    orbit as the fallback): each row's orbit is a fixed point of the step map on that staircase, with
    the J0 of that step, and continuation reaches the same orbit."""
    import pandas as pd

    from studies.planar_biped.stages import follow_orbit, stage_efficiency
    from pipeline.limit_cycle import LimitCycleError, fixed_point
    from pipeline.schema import validate
    from pipeline.store import Artifact

    study = validate(
        compose(
            [
                "robot=planar_biped",
                "controller=hzd_bezier",
                "design=hzd_given",
                "evaluation=terrain",
                "evaluation.terrain.efficiency_changes=[0.015,0.0]",
                "evaluation.terrain.efficiency_increment=0.01",
            ]
        )
    )
    fp = fixed_point(sm, ROBOT.x_guess(), U_GAIT, np.zeros(1), 1e-10, 30, 1e-6)
    lc = Artifact("limit_cycle", "test", pd.DataFrame({"x_star": fp.x}), {"u": list(U_GAIT)}, {}, {}, {}, None)
    table, summary = stage_efficiency(sm, study, lc)
    assert list(table["step_change_m"]) == [0.015, 0.0] and summary["increment_m"] == 0.01
    for row in table.itertuples():
        assert row.stable and row.max_floquet < 1.0 and row.walks_onto_it and row.found_by == "walking onto it"
        x = np.asarray(row.x_orbit)
        x1, info = sm.step(x, U_GAIT, [row.step_change_m])
        assert info.ok and np.max(np.abs(x1 - x)) < 1e-8
        assert row.J0_J_per_m == pytest.approx(sum(info.positive_work.values()) / info.step_length, rel=1e-6)
    flat, up = table.iloc[1], table.iloc[0]
    np.testing.assert_allclose(flat.x_orbit, fp.x, atol=1e-8)
    assert up.J0_J_per_m > flat.J0_J_per_m  # climbing costs work
    # continuation from the flat orbit in steps of 0.5 cm reaches the same orbit
    cont = follow_orbit(sm, fp.x, U_GAIT, 0.015, 0.005, 1e-8, 20, 1e-6)
    np.testing.assert_allclose(cont.x, up.x_orbit, atol=1e-6)
    with pytest.raises(
        LimitCycleError, match=r"beyond \+0\.0[0-9]+ m per step"
    ):  # the starting gait scuffs on 10 cm stairs
        follow_orbit(sm, fp.x, U_GAIT, 0.1, 0.05, 1e-8, 20, 1e-6)


def test_gait_study_stages_run_report_and_rerun_from_the_store(tmp_path):
    """Every stage of a gait study on tiny budgets; the report has both of the study's tables; a rerun
    reads every stage from the store; a design that stops outside its constraints says so at the report's top."""
    from html import escape

    import pandas as pd

    from studies.planar_biped.gait_design import unmet_constraints
    from pipeline.schema import validate
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore
    from reports import write_report

    csv = tmp_path / "course.csv"
    pd.DataFrame({"height_change": [0.01, -0.01, 0.0]}).to_csv(csv, index=False)
    study = validate(
        compose(
            [
                "robot=planar_biped",
                "controller=hzd_bezier",
                "design=hzd_robust_scaled",
                "evaluation=terrain",
                "design.gait.max_iterations=2",
                "design.gait.robust_heights=[0.02]",
                "evaluation.terrain.n_terrains=2",
                "evaluation.terrain.max_steps=15",
                "executor.workers=1",
                "evaluation.terrain.efficiency_changes=[0.0]",
                f"evaluation.terrain.replay_csv={csv}",
                f"store={tmp_path / 'artifacts'}",
            ]
        )
    )
    run = run_study(study, ArtifactStore(study.store))
    assert list(run.artifacts) == ["gait_design", "limit_cycle", "terrain_evaluation", "efficiency"]
    te = run.artifacts["terrain_evaluation"]
    assert sorted(te.table["kind"].unique()) == ["replay", "sloped", "step"]
    assert set(te.summary["statistics"]) == {"step", "sloped", "replay"}
    assert all((te.table["steps"] <= 15) & (te.table["finished"] == (te.table["steps"] == 15)))
    # per step: the minimum angular momentum about the stance foot and the impact loss, one each per completed step
    assert all(
        len(a) == len(b) == n
        for a, b, n in zip(
            te.table["per_step_min_angular_momentum"], te.table["per_step_impact_loss_J"], te.table["steps"]
        )
    )
    assert "median_step_min_angular_momentum" in te.summary["statistics"]["step"]
    replay = te.table[te.table["kind"] == "replay"].iloc[0]
    assert len(replay["per_step_min_angular_momentum"]) == len(te.summary["replay"]["speed"]) == replay["steps"]
    gd = run.artifacts["gait_design"]
    assert len(gd.table) == gd.table["name"].nunique() > 100  # one row per constraint
    assert gd.summary["robust"] == "scaled"
    html = write_report(run, tmp_path / "report.html").read_text()
    for text in (
        "Steps before falling",
        "Periodic efficiency",
        "S_4cm",
        "4616",
        "Constraints at the solution",
        "angular momentum about the stance foot",
        "phase start (tau = 0 at)",
        "each step&#x27;s impact",
    ):
        assert text in html
    # two SNOPT iterations from the starting gait (which misses the retraction constraints) end outside them: the
    # report says so at its top, naming the worst constraint missed
    unmet = unmet_constraints(gd.table, study.design.gait.constraint_tolerance)
    assert unmet and "The gait design stopped outside its constraints" in html
    assert html.index("stopped outside its constraints") < html.index("Steps before falling")
    assert escape(unmet[0]["name"]) in html
    again = run_study(study, ArtifactStore(study.store))
    assert all(a.cached for a in again.artifacts.values())


def test_unmet_constraints_are_the_ones_past_the_tolerance_worst_first():
    """What the report and the log name when a design stops outside its constraints."""
    import pandas as pd

    from studies.planar_biped.gait_design import describe_unmet, unmet_constraints

    table = pd.DataFrame(
        [
            {"name": "periodic_phase_rate", "value": -2.8e-5, "lower": 0.0, "upper": 0.0, "violation": 2.8e-5},
            {"name": "friction_use@tau=0.988", "value": 1.2059, "lower": -np.inf, "upper": 0.6, "violation": 0.6059},
            {"name": "speed", "value": 0.7499991, "lower": 0.75, "upper": np.inf, "violation": 8.9e-7},
            {"name": "clearance_mid_stance", "value": 0.02, "lower": 0.05, "upper": np.inf, "violation": 0.03},
        ]
    )
    unmet = unmet_constraints(table, 1e-6)
    assert [r["name"] for r in unmet] == ["friction_use@tau=0.988", "clearance_mid_stance", "periodic_phase_rate"]
    assert describe_unmet(unmet, limit=2) == (
        "friction_use@tau=0.988 = 1.206 (at most 0.6, off by 0.61); "
        "clearance_mid_stance = 0.02 (at least 0.05, off by 0.03); and 1 more"
    )
    assert describe_unmet(unmet[2:]) == "periodic_phase_rate = -2.8e-05 (= 0, off by 2.8e-05)"
    assert unmet_constraints(table, 1.0) == []


def test_a_robust_design_can_start_from_the_nominal_gaits_design(tmp_path, sm):
    """design.gait.start = nominal: the robust design starts from the Nominal gait's design, an artifact of its own
    that a Nominal job on the same store shares (read, not designed again); where a design starts is hashed only
    for a robust design from the Nominal one (the only design that reads it). start_perturbation scales the start's
    Bezier coefficients."""
    from studies.planar_biped.stages import GAIT_STAGES, stage_configs, stage_gait_design
    from pipeline.schema import validate
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore, stage_key

    base = [
        "robot=planar_biped",
        "controller=hzd_bezier",
        "evaluation=terrain",
        "design.gait.max_iterations=1",
        "design.gait.robust_heights=[0.02]",
        "evaluation.terrain.n_terrains=1",
        "evaluation.terrain.max_steps=3",
        "evaluation.terrain.kinds=[step]",
        "evaluation.terrain.efficiency_changes=[0.0]",
        "executor.workers=1",
        f"store={tmp_path / 'artifacts'}",
    ]
    nominal = validate(compose([*base, "design=hzd_nominal"]))
    robust = validate(compose([*base, "design=hzd_robust_scaled", "design.gait.start=nominal"]))
    given = validate(compose([*base, "design=hzd_robust_scaled"]))
    assert "start" not in stage_configs(given)["gait_design"]["design"]["gait"]
    assert stage_configs(robust)["gait_design"]["design"]["gait"]["start"] == "nominal"
    # the Nominal gait starts from controller.nominal whatever start says
    assert stage_configs(
        validate(compose([*base, "design=hzd_nominal", "design.gait.start=nominal"]))
    ) == stage_configs(nominal)

    nominal_design = run_study(nominal, ArtifactStore(nominal.store)).artifacts["gait_design"]
    run = run_study(robust, ArtifactStore(robust.store))
    start, gd = run.artifacts["nominal_gait_design"], run.artifacts["gait_design"]
    assert start.cached and start.key == nominal_design.key
    assert gd.upstream == {"start": start.key} and not gd.cached
    assert gd.summary["u_initial"] == start.summary["u"] != list(robust.controller.nominal)
    assert gd.summary["x_guess"] == start.summary["x0"]
    assert gd.summary["started_from"] == f"the Nominal gait's design (gait_design/{start.key})"
    assert gd.summary["robust"] == "scaled"
    assert gd.key != stage_key(
        "gait_design", stage_configs(given)["gait_design"], {}, GAIT_STAGES["gait_design"].version
    )

    # the start's beta times 1 + p, its phase range kept
    assert stage_configs(given)["gait_design"]["design"]["gait"]["start_perturbation"] == 0.0
    tiny = validate(compose([*base, "design=hzd_robust_scaled", "design.gait.start_perturbation=1e-12"]))
    assert stage_configs(tiny)["gait_design"]["design"]["gait"]["start_perturbation"] == 1e-12
    _, summary = stage_gait_design(sm, tiny)
    u = np.array(tiny.controller.nominal)
    assert summary["u_initial"] == [*(u[:-2] * (1.0 + 1e-12)), *u[-2:]] != list(u)
    assert summary["started_from"] == "controller.nominal, its beta times 1 + 1e-12"


def test_the_robust_deviation_reads_the_laws_switch_at_tau_1_on_each_side(sm):
    """Past tau = 1 the law holds its end posture, so its torque changes branch there. A step down from the starting
    gait runs past tau = 1: phase_series puts the interpolated state at tau = 1 in twice, with each branch's
    torque, each near the samples on its own side; the nominal ends there on the designed range's side. Read as
    sampled, a strike at tau = 1 would carry either branch's torque as rounding put it, and the cost would jump."""
    from studies.planar_biped.gait_design import GaitProblem
    from pipeline.schema import validate

    g = validate(
        compose(["robot=planar_biped", "controller=hzd_bezier", "design=hzd_robust_scaled", "evaluation=terrain"])
    ).design.gait
    problem = GaitProblem(sm, g, robust="scaled")
    tr = problem.trace(ROBOT.x_guess(), U_GAIT, -0.03)
    tau0 = ROBOT.step_tau(tr.x[:, :5], U_GAIT)
    k = int(np.flatnonzero(tau0 >= 1.0)[0])
    assert tr.info.ok and tau0[-1] > 1.0 and 0 < k < len(tau0) - 1  # it runs past tau = 1 for several samples
    tau, x, torque = problem.phase_series(tr, U_GAIT)
    assert len(tau) == len(tau0) + 2 and list(tau[k : k + 2]) == [1.0, 1.0]
    np.testing.assert_array_equal(np.delete(tau, [k, k + 1]), tau0)
    np.testing.assert_array_equal(x[k], x[k + 1])
    left, right = torque[k], torque[k + 1]
    jump = np.max(np.abs(right - left))
    assert jump > 10.0  # N m at the joints: the branches differ
    assert np.max(np.abs(left - tr.torque[k - 1])) < 0.2 * jump and np.max(np.abs(right - tr.torque[k])) < 0.2 * jump
    tau_n, x_n, torque_n = problem.phase_series(tr, U_GAIT, keep_past=False)
    assert tau_n[-1] == 1.0 and len(tau_n) == k + 1
    np.testing.assert_array_equal(torque_n[-1], left)
    # a step that ends inside the range is read as sampled
    up = problem.trace(ROBOT.x_guess(), U_GAIT, 0.03)
    assert ROBOT.step_tau(up.x[:, :5], U_GAIT)[-1] < 1.0
    assert problem.phase_series(up, U_GAIT)[2] is up.torque


def test_the_stance_foot_slips_beyond_the_ground_friction():
    """The compiled engine's contact check: a friction coefficient below the gait's friction use is a slip."""
    par = ROBOT.params
    sm = make_step_map(ROBOT, "compiled", tolerance=1e-10)
    tr = sm.trace(ROBOT.x_guess(), U_GAIT, [0.0], dt=0.002)
    use = np.max(np.abs(tr.grf[:, 0]) / tr.grf[:, 1])
    assert tr.info.ok and 0.05 < use < 1.0 and np.all(tr.grf[:, 1] > 0)
    for mu, slips in ((1.2 * use, False), (0.8 * use, True)):  # one compiled module for every mu > 0
        robot = type(ROBOT)(type(par)(**{**vars(par), "ground_friction": mu}))
        _, info = make_step_map(robot, "compiled", tolerance=1e-10).step(ROBOT.x_guess(), U_GAIT, [0.0])
        assert (info.outcome is Outcome.FALL and info.reason == "slipped") == slips, (mu, info)
