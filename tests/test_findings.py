"""The published findings the README and docs/ report, re-measured through the pipeline (marked slow: `pytest -m slow`).

These run the real studies on their real budgets (100-step bouts, 20 held-out patterns), so they take minutes and are
not in the default run. Each asserts a finding of the study that our runs reproduce, with the figure we measured in the
docstring; a change to the model, the engine or the design that loses the finding fails here.
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow

LEG = 1.09  # m: the walker's leg length (the study's tolerances are in % of it)


@pytest.fixture(scope="module")
def walker_store(tmp_path_factory):
    """One store for the module, so the families share the gait search and its fixed point."""
    return tmp_path_factory.mktemp("findings") / "artifacts"


def _run(store, *overrides: str) -> dict:
    """Compose, validate and run one study on ``store``; its artifacts by stage."""
    from conftest import compose

    from pipeline.schema import validate
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore

    study = validate(compose([*overrides, f"store={store}"]))
    return run_study(study, ArtifactStore(store)).artifacts


def _lqr_evaluation(store, controller: str, *overrides: str) -> dict:
    """The evaluate summary of the LQR gain on the phase-start-falls walker, ground height, normal speed."""
    return _run(
        store,
        "+experiment=[walker3d/lqr,walker3d/phase_start_falls]",
        f"controller={controller}",
        "disturbance=ground_height",
        "robot.params.gait=normal",
        "evaluation.energy_levels=0",
        *overrides,
    )["evaluate"].summary


def _held_out_lqr(store, controller: str, *overrides: str) -> float:
    """The LQR gain's maximum tolerable ground height on the 20 held-out patterns, in % of the leg."""
    held = _lqr_evaluation(store, controller, *overrides)["held_out"]
    assert held["patterns"] == list(range(1, 21))
    return 100.0 * held["h_mean"] / LEG


def test_walker3d_lqr_pushoff_is_the_best_single_family_at_r_001(walker_store):
    """The study's LQR column (spec section 7): push-off 2.94 % of the leg, foot placement 1.50, step width 0.96,
    ankle roll 0.12. On the phase-start-falls model with LQR's input weight at R = 0.01 (docs/studies/walker3d.md)
    we hold out 2.83, 1.50, 1.00 and 0.81: push-off first, 1.89x foot placement."""
    h = {
        c: _held_out_lqr(walker_store, c, "design.lqr.R=0.01")
        for c in ("pushoff", "foot_placement", "step_width", "ankle_roll")
    }
    others = {c: v for c, v in h.items() if c != "pushoff"}
    assert h["pushoff"] > 1.5 * max(others.values()), h
    # near the study's LQR figures where ours are (docs/studies/walker3d.md)
    assert 2.3 < h["pushoff"] < 3.4 and 1.2 < h["foot_placement"] < 1.8, h


def test_walker3d_gait_sensitivity_norm_ranks_the_lqr_tolerances_where_the_studys_did_not(walker_store):
    """Where ours differ from the study (spec section 7: neither the largest Floquet multiplier nor the gait
    sensitivity norm correlates with the tolerance ranking; from its figures the rank correlations are -0.05 and
    +0.60). On the phase-start-falls model at R = 0.01 (docs/studies/walker3d.md) the five families' norms fall
    exactly as their held-out tolerances rise (all inputs 0.565, push-off
    1.30, foot placement 2.73, step width 3.02, ankle roll 6.28 against 3.06, 2.83, 1.50, 1.00, 0.81 % of the leg):
    Spearman -1, p = 2/120; the multipliers' is -0.40."""
    from studies.walker3d.findings import spearman

    h, norm, mult = [], [], []
    for c in ("step_width", "foot_placement", "ankle_roll", "pushoff", "all_inputs"):
        ev = _lqr_evaluation(walker_store, c, "design.lqr.R=0.01")
        h.append(ev["held_out"]["h_mean"])
        norm.append(ev["gait_sensitivity_norm"])
        mult.append(ev["closed_loop_max_multiplier"])
    assert spearman(h, norm) == (-1.0, 2 / 120), (h, norm)
    assert abs(spearman(h, mult)[0]) < 0.9, (h, mult)


def test_walker3d_cmaes_improves_pushoff_on_its_lqr_seed(walker_store):
    """CMA-ES improves on LQR (the study: push-off 2.94 to 7.80 % of the leg). The table's CMA-ES (population 30,
    a new draw each generation, stable gains only) from the R = 0.01 seed, cut to 20 generations: 5.94 % of the leg
    held out against the seed's 2.83, 2.10x."""
    a = _run(
        walker_store,
        "+experiment=[walker3d/table2,walker3d/phase_start_falls]",
        "controller=pushoff",
        "design.lqr.R=0.01",
        "design.cmaes.patterns=per_generation",
        "design.cmaes.stable_only=true",
        "design.cmaes.max_generations=20",
        "evaluation.energy_levels=0",
    )
    assert a["cmaes"].summary["generations"] == 20
    held, seed = a["evaluate"].summary["held_out"], a["evaluate"].summary["held_out_seed"]
    assert seed["gains_from"] == "lqr" and held["patterns"] == seed["patterns"]
    assert held["h_mean"] > 1.5 * seed["h_mean"], (held["h_mean"], seed["h_mean"])


@pytest.mark.xfail(
    strict=True,
    reason=(
        "not reproduced: the preset's S_4cm walks 1.8x / 2.6x Nominal's mean steps (5.02 / 8.06 against 2.82 / 3.08), "
        "its design 2.6e-5 outside its constraints (docs/studies/planar_biped.md). strict: a pass fails, so that this "
        "mark goes when it holds"
    ),
)
def test_planar_biped_s4cm_outlives_nominal_on_random_terrain(tmp_path):
    """The planar biped study's finding (docs/studies/planar_biped.md): the gait designed against step changes of +-2
    and
    +-4 cm (S_4cm) survives far longer on random terrain than the nominal gait, each designed within the spec's
    constraints. With the preset's designs (docs/studies/planar_biped.md; 50 step and 50 sloped terrains) S_4cm walks
    a mean 5.02 and 8.06 steps against Nominal's 2.82 and 3.08. The study's S_4cm survives thousands of steps: only
    the ratio is the finding checked here, over 5x."""
    from studies.planar_biped.gait_design import describe_unmet, unmet_constraints

    store = tmp_path / "artifacts"
    runs = {
        design: _run(store, "+experiment=planar_biped/gaits", f"design={design}", "executor.workers=2")
        for design in ("hzd_nominal", "hzd_robust_scaled")
    }
    for design, arts in runs.items():
        unmet = unmet_constraints(arts["gait_design"].table, 1e-6)  # design.gait.constraint_tolerance
        assert not unmet, (design, describe_unmet(unmet))
    stats = {design: arts["terrain_evaluation"].summary["statistics"] for design, arts in runs.items()}
    for kind in ("step", "sloped"):
        assert stats["hzd_robust_scaled"][kind]["mean"] > 5.0 * stats["hzd_nominal"][kind]["mean"], (kind, stats)
